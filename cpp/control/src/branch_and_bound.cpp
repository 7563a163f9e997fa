// The branch-and-bound's search over the table intervals (bounds: branch_and_bound.hpp).
#include "branch_and_bound.hpp"

#include "manreg/real.hpp"
#include "projection_refine.hpp"
#include "projection_tube.hpp"

namespace manreg {
inline namespace MANREG_ABI {
namespace projection {

struct BranchAndBound::Search {
  const Projector& s;
  const Vec7& z;
  Solve& best;
  int& evaluations;
  int used = 0;
  int cap = kProjectionEvaluationCap;
  // A window [window_a, window_b] known to hold no point better than best (empty: a >= b);
  // certify_blocks: Tube::window of the warm answer window_of, found when first needed.
  Real window_a = 0.0, window_b = 0.0;
  const Solve* window_of = nullptr;
  // certify_blocks: a point below best ends the search (the certificate has failed).
  bool stop_on_better = false;
  bool capped = false;
  Real rel = 0.0, abs = 0.0, threshold = 0.0;
  Real slack = 0.0;  // certify_blocks: points within it below best do not count
  // Table intervals done - 1 and done: Newton found a critical point in them and the cost
  // is convex on both, so it is their minimum (-1: none).
  int done = -1;

  // The stated tolerance around best: afterwards nothing costs below the threshold.
  void set_tolerance() noexcept {
    rel = std::max(s.options_.hysteresis, kProjectionRelativeTolerance);
    abs = kProjectionAbsoluteTolerance * (1.0 + z.dot(s.P_ * z));
    threshold = best.p.cost - rel * best.p.cost - abs - slack;
  }
  // The same with a smaller abs (a higher threshold: a stronger certificate), from the query's
  // table coordinates: without yaw coupling |U pv|^2 + (s wrap(psi))^2 <= z^T P z.
  void set_tolerance(const Table::Query& q) noexcept {
    rel = std::max(s.options_.hysteresis, kProjectionRelativeTolerance);
    Real q2 = q.psi * q.psi;
    for (Real x : q.q) q2 += x * x;
    abs = kProjectionAbsoluteTolerance * (1.0 + q2);
    threshold = best.p.cost - rel * best.p.cost - abs - slack;
  }

  // A point better by rounding alone (a bisection midpoint beside the polished critical
  // point, its tau up to sqrt(eps c / H) away) does not replace the best: kTieFloor <= rel,
  // so the threshold, and with it the certificate, is unchanged.
  void offer(const Point& p, ProjectionStatus status) noexcept {
    if (!(p.cost < best.p.cost - kTieFloor * best.p.cost - slack)) return;
    best.p = p;
    best.status = status;
    threshold = best.p.cost - rel * best.p.cost - abs - slack;
    if (stop_on_better) capped = true;
  }
  End eval(Real tau) noexcept {
    Point p;
    Refine::evaluate(s, z, tau, p);
    ++evaluations;
    ++used;
    offer(p, ProjectionStatus::converged);
    return End{tau, p.cost, s.yaw_scale_ * p.ey, p.cp, p.g, p.H, true};
  }

  // Every point of the knot-free [a, b] (table interval k) that may beat the threshold.
  void node(const End& a0, const End& b0, int k) noexcept {
    // The pending nodes' ends, right to left: node i is [ends[i + 1], ends[i]] (one End a node:
    // the stack of a 32-bit target stays small), the last is the current one.
    End ends[97];
    int n = 2;
    ends[0] = b0;
    ends[1] = a0;
    const Real Y = s.interval_yaw_rate_[static_cast<std::size_t>(k)];
    const Real L = s.interval_speed_[static_cast<std::size_t>(k)];
    const Real A = s.interval_accel_[static_cast<std::size_t>(k)];
    const std::size_t block = static_cast<std::size_t>(k / kPruneBlock);
    const Real J = s.bound_block_jerk_[block], jumps = s.bound_block_accel_jump_[block];
    // The Taylor bound from an evaluated end over width w (no yaw kink inside).
    auto taylor = [&](const End& e, Real dir, Real w) {
      return e.jet ? taylor_bound(e, dir, w, L, A, J, jumps) : -kInf;
    };
    while (n > 1) {
      const End na = ends[--n], nb = ends[n - 1];  // popped [na, nb]
      const Kink kk = kink(s, na, nb, Y);
      Real bound = node_bound(s, na, nb, k, kk);
      if (bound < threshold && kk == Kink::none && (na.jet || nb.jet)) {
        // Each end over the whole node, or both over their halves.
        const Real w = nb.tau - na.tau;
        bound = std::max({bound, taylor(na, 1.0, w), taylor(nb, -1.0, w),
                          std::min(taylor(na, 1.0, 0.5 * w), taylor(nb, -1.0, 0.5 * w))});
      }
      if (!(bound < threshold)) continue;
      if (used >= cap) {
        capped = true;
        return;
      }
      if (kk == Kink::none && convex(s, na, nb, k)) {
        // One minimum here: Newton with both edges as clamps finds it.
        const Solve r = Refine::newton(s, z, 0.5 * (na.tau + nb.tau), na.tau, nb.tau, true, true,
                                       std::max(s.options_.max_iterations, kPolishIterations));
        evaluations += r.evaluations;
        used += r.evaluations;
        if (r.status != ProjectionStatus::not_converged) {
          offer(r.p, ProjectionStatus::converged);
          continue;
        }
      }
      const Real mid = 0.5 * (na.tau + nb.tau);
      if (!(mid > na.tau && mid < nb.tau) || n + 1 > 96) continue;  // resolved to an ulp
      ends[n++] = eval(mid);                                        // [mid, nb] after [na, mid]
      ends[n++] = na;
    }
  }

  // Table interval k = [tau_k, tau_k+1], cut at floor and at the knots inside it.
  void interval(int k, const End& ea, const End& eb, Real floor) noexcept {
    if (!(eb.tau > floor)) return;
    const Real L = s.interval_speed_[static_cast<std::size_t>(k)];
    auto first = std::upper_bound(s.knots_.begin(), s.knots_.end(), ea.tau);
    auto last = first;
    Real jump = 0.0;
    while (last != s.knots_.end() && *last <= eb.tau) {
      jump += s.knot_jump_[static_cast<std::size_t>(last - s.knots_.begin())];
      ++last;
    }
    const bool cut = ea.tau < floor;
    if (first == last && !cut) {
      node(ea, eb, k);
      return;
    }
    // A coarse bound first: every point is within L w of an end on its own piece, plus
    // the jumps between.
    const Real w = eb.tau - ea.tau;
    const Real d = std::sqrt(std::min(lattice_cost(s, ea), lattice_cost(s, eb))) - L * w - jump;
    if (d > 0.0 && !(d * d < threshold)) return;
    End start = cut ? eval(floor) : ea;
    for (auto kn = first; kn != last; ++kn) {
      if (!(*kn > start.tau)) continue;
      const End left = eval(std::nextafter(*kn, -kInf));
      if (left.tau >= start.tau) node(start, left, k);
      if (*kn >= eb.tau) return;  // the sample at tau_k+1 is the right side
      start = eval(*kn);
    }
    node(start, eb, k);
  }

  // Which intervals of block b may hold a point below the threshold, from m = min(ca, cb)
  // (P without yaw coupling): none where m >= lip (the Lipschitz bound), nor, where m is
  // below kinkless (then no yaw kink can be inside: |dy| <= sqrt(m)), where m >= quad (the
  // curvature bound, increasing in m: root of x^2 - B x - C = threshold). Both take the
  // knot jumps only in a block that holds a knot.
  struct Filter {
    Real lip, quad, kinkless;
    bool near(Real m) const noexcept { return m < lip && !(m < kinkless && m >= quad); }
  };
  Filter filter(int b) const noexcept {
    const int N = s.table_size_;
    const bool periodic = s.trajectory_.periodic();
    const int intervals = periodic ? N : N - 1;
    const int b0 = b * kPruneBlock, b1 = std::min(b0 + kPruneBlock, intervals);
    const Real h = s.spacing_, sq = std::sqrt(threshold);
    const Real L = s.bound_block_speed_[static_cast<std::size_t>(b)];
    const Real A = s.bound_block_accel_[static_cast<std::size_t>(b)];
    const Real Y = s.bound_block_yaw_rate_[static_cast<std::size_t>(b)];
    // Knots in (tau_b0, tau_b1]: those interval() cuts at.
    const bool knotted =
        s.max_interval_jump_ > 0.0 &&
        std::upper_bound(s.knots_.begin(), s.knots_.end(), Table::sample_tau(s, b0)) !=
            std::upper_bound(s.knots_.begin(), s.knots_.end(),
                             b1 >= N ? s.trajectory_.duration() : Table::sample_tau(s, b1));
    const Real reach = sq + L * h + (knotted ? s.max_interval_jump_ : 0.0);
    const Real B = 0.25 * A * h * h, C = 0.25 * (L * L + L * h * A) * h * h;
    const Real root = 0.5 * (B + std::sqrt(B * B + 4.0 * (C + threshold)));
    const Real open = std::max<Real>(0.0, kPi * s.yaw_scale_ - Y * h);
    const Real inner = knotted ? kInf : root * root * (1.0 + by_scalar(1e-12, 1e-4f));
    return Filter{reach * reach, inner, open * open};
  }

  // The intervals of the blocks the pruned scan kept (its cutoff is above the threshold,
  // its radii the same), whose smallest sample is near enough: an interval is skipped when
  // min(ca, cb) >= (sqrt(threshold) + L h + jumps)^2 (the Lipschitz bound), or filter()'s
  // curvature bound says so.
  void run_kept(const Table::Query& q, const Table::Scan& scan) noexcept {
    const int N = s.table_size_;
    const bool periodic = s.trajectory_.periodic();
    const int intervals = periodic ? N : N - 1;
    const Real T = s.trajectory_.duration();
    auto tau_of = [&](int i) { return i >= N || (!periodic && i == N - 1) ? T : i * s.spacing_; };
    for (int j = 0; j < scan.kept_count && !capped; ++j) {
      if (!(threshold > 0.0)) return;
      const int b = scan.kept[j];
      const int b0 = b * kPruneBlock, b1 = std::min(b0 + kPruneBlock, intervals);
      const Filter f = filter(b);
      // Every interval's min(ca, cb) is at least the smallest sample of the block and the
      // next block's first (the last interval's right end).
      const Real lowest = std::min(scan.kept_min[j], Table::sample_cost(s, q, b1 >= N ? 0 : b1));
      if (!(lowest < f.lip) || (lowest >= f.quad && f.lip <= f.kinkless)) continue;
      // The costs of samples b0 .. b1 (b1 = N: sample 0) with the scan's kernel, which gives
      // sample_cost's values bit for bit without yaw coupling (the only case here).
      Real cost[kPruneBlock + 1];
      const int last = std::min(b1, N - 1);
      Table::block_costs<false>(s, q, b0, last - b0 + 1, cost);
      if (b1 >= N) cost[b1 - b0] = Table::sample_cost(s, q, 0);
      for (int k = b0; k < b1 && !capped; ++k) {
        if (!f.near(std::min(cost[k - b0], cost[k + 1 - b0]))) continue;
        if (k == done - 1 || k == done) continue;  // certified by the polish
        const End ea = sample_end(s, q, k, tau_of(k)), eb = sample_end(s, q, k + 1, tau_of(k + 1));
        interval(k, ea, eb, -kInf);
      }
    }
  }

  // All table intervals, skipping the blocks and groups that the triangle inequality
  // puts above the threshold.
  void run(const Table::Query& q, Real floor) noexcept {
    const int N = s.table_size_;
    const bool periodic = s.trajectory_.periodic();
    const int intervals = periodic ? N : N - 1;
    const Real T = s.trajectory_.duration();
    auto tau_of = [&](int i) { return i >= N || (!periodic && i == N - 1) ? T : i * s.spacing_; };
    auto below = [&](int i, Real radius) {
      const Real d = std::sqrt(lattice_cost(s, sample_end(s, q, i, tau_of(i)))) - radius;
      return d <= 0.0 || d * d < threshold;
    };
    constexpr int kGroupIntervals = kPruneBlock * kPruneGroup;
    const int groups = static_cast<int>(s.bound_group_radius_.size());
    for (int g = 0; g < groups && !capped; ++g) {
      if (!(threshold > 0.0)) return;
      const int g0 = g * kGroupIntervals;
      if (tau_of(std::min(g0 + kGroupIntervals, intervals)) <= floor) continue;
      if (!below(Table::anchor(s, g0, kGroupIntervals),
                 s.bound_group_radius_[static_cast<std::size_t>(g)]))
        continue;
      for (int b = g * kPruneGroup;
           b < std::min((g + 1) * kPruneGroup, static_cast<int>(s.bound_block_radius_.size())) &&
           !capped;
           ++b)
        block(q, b, floor);
    }
  }

  // Every interval of block b that the triangle inequality and the Lipschitz bound leave.
  void block(const Table::Query& q, int b, Real floor) noexcept {
    const int N = s.table_size_;
    const bool periodic = s.trajectory_.periodic();
    const int intervals = periodic ? N : N - 1;
    const Real T = s.trajectory_.duration();
    auto tau_of = [&](int i) { return i >= N || (!periodic && i == N - 1) ? T : i * s.spacing_; };
    const int b0 = b * kPruneBlock, b1 = std::min(b0 + kPruneBlock, intervals);
    if (tau_of(b1) <= floor || b0 >= b1) return;
    const Real d =
        std::sqrt(lattice_cost(s, sample_end(s, q, Table::anchor(s, b0, kPruneBlock),
                                             tau_of(Table::anchor(s, b0, kPruneBlock))))) -
        s.bound_block_radius_[static_cast<std::size_t>(b)];
    if (!(d <= 0.0 || d * d < threshold)) return;
    // Without yaw coupling: the block's sample costs by the scan's kernel and filter() first
    // (no square root per interval).
    Real cost[kPruneBlock + 1];
    const bool filtered = !s.yaw_coupled_;
    Filter f{kInf, kInf, 0.0};
    if (filtered) {
      f = filter(b);
      const int last = std::min(b1, N - 1);
      Table::block_costs<false>(s, q, b0, last - b0 + 1, cost);
      if (b1 >= N) cost[b1 - b0] = Table::sample_cost(s, q, 0);
    }
    End ea = sample_end(s, q, b0, tau_of(b0));
    for (int k = b0; k < b1 && !capped; ++k) {
      if (filtered && !f.near(std::min(cost[k - b0], cost[k + 1 - b0]))) continue;
      if (filtered && k > b0) ea = sample_end(s, q, k, tau_of(k));
      const End eb = sample_end(s, q, k + 1, tau_of(k + 1));
      // Quick Lipschitz test before the full bound.
      const Real L = s.interval_speed_[static_cast<std::size_t>(k)];
      const Real lip = 0.5 * (std::sqrt(lattice_cost(s, ea)) + std::sqrt(lattice_cost(s, eb)) -
                              L * (eb.tau - ea.tau)) -
                       s.max_interval_jump_;
      if (lip <= 0.0 || lip * lip < threshold) outside_window(k, ea, eb, floor);
      ea = eb;
    }
  }

  // Table interval k less the window.
  void outside_window(int k, const End& ea, const End& eb, Real floor) noexcept {
    if (window_of != nullptr) {
      Tube::window(s, *window_of, window_a, window_b);
      window_of = nullptr;
    }
    if (!(window_a < window_b) || !(eb.tau > window_a && ea.tau < window_b)) {
      interval(k, ea, eb, floor);
      return;
    }
    if (ea.tau >= window_a && eb.tau <= window_b) return;
    const bool knot_free = std::upper_bound(s.knots_.begin(), s.knots_.end(), ea.tau) ==
                           std::upper_bound(s.knots_.begin(), s.knots_.end(), eb.tau);
    if (!knot_free || floor > -kInf) {
      interval(k, ea, eb, floor);
      return;
    }
    if (ea.tau < window_a) node(ea, eval(window_a), k);
    if (eb.tau > window_b && !capped) node(eval(window_b), eb, k);
  }
};

bool BranchAndBound::certify(const Projector& s, const Vec7& z, const Table::Query& q,
                             const Table::Scan& scan, Solve& best, int& evaluations, Real floor,
                             int polished) noexcept {
  Search search{s, z, best, evaluations};
  if (polished >= 1 && polished + 1 < s.table_size_ &&
      (s.knots_.empty() ||
       std::upper_bound(s.knots_.begin(), s.knots_.end(), Table::sample_tau(s, polished - 1)) ==
           std::upper_bound(s.knots_.begin(), s.knots_.end(),
                            Table::sample_tau(s, polished + 1)))) {
    bool ok = true;
    for (int k = polished - 1; k <= polished && ok; ++k) {
      const End ea = sample_end(s, q, k, Table::sample_tau(s, k)),
                eb = sample_end(s, q, k + 1, Table::sample_tau(s, k + 1));
      ok = convex(s, ea, eb, k) &&
           kink(s, ea, eb, s.interval_yaw_rate_[static_cast<std::size_t>(k)]) == Kink::none;
    }
    if (ok) search.done = polished;
  }
  search.set_tolerance();
  if (!(search.abs < kInf)) return true;
  if (!scan.kept_all && !s.yaw_coupled_ && !(floor > 0.0))
    search.run_kept(q, scan);
  else
    search.run(q, floor);
  return !search.capped;
}

bool BranchAndBound::capsule_near(const Projector& s, const Table::Query& q, int l, int n,
                                  Real reach) noexcept {
  const Real r = s.capsule_radius_[static_cast<std::size_t>(s.capsule_offset_[l] + n)];
  const Real need = r + reach;
  if (!(need < kInf)) return true;
  const int N = s.table_size_;
  const int i0 = (n << l) * kPruneBlock;
  int i1 = std::min(((n + 1) << l) * kPruneBlock, s.trajectory_.periodic() ? N : N - 1);
  if (i1 >= N) i1 -= N;  // periodic: sample N is sample 0
  const Real half = kPi * s.yaw_scale_, period = 2.0 * half;
  const Real* yaw = Table::row(s, 7);
  const Real dy = Table::wrap_scaled(yaw[i1] - yaw[i0], half, period);
  // Another turn of the yaw may be as near (its rounding: a few ulps of the period).
  if (half * (1.0 - 16.0 * kEps) - std::abs(dy) < need) return true;
  const Real ey = Table::wrap_scaled(q.psi - yaw[i0], half, period);
  Real ed = ey * dy, dd = dy * dy, ee = ey * ey;
  const Real* row = Table::row(s, 0);
  const std::size_t stride = static_cast<std::size_t>(s.table_stride_);
  for (int k = 0; k < 6; ++k, row += stride) {
    const Real a = row[i0];
    const Real e = q.q[k] - a, d = row[i1] - a;
    ed += e * d;
    dd += d * d;
    ee += e * e;
  }
  // |e - t d|^2 at the nearest t of [0, 1]. Rounding: a few ulps of ee + dd, and of the
  // period in the yaw difference (t's own error moves the value to second order only).
  const Real t = dd > 0.0 ? std::min<Real>(std::max<Real>(ed / dd, 0.0), 1.0) : 0.0;
  const Real gap2 = ee - t * (2.0 * ed - t * dd);
  return gap2 < need * need + 32.0 * kEps * (ee + dd + half * std::abs(ey));
}

void BranchAndBound::capsules_near(const Projector& s, const Table::Query& q, const int* l,
                                   const int* n, Real reach, bool* near) noexcept {
#if defined(MANREG_TABLE_SSE2)
  const int N = s.table_size_;
  const int last = s.trajectory_.periodic() ? N : N - 1;
  int i0[2], i1[2];
  Real r[2];
  for (int k = 0; k < 2; ++k) {
    i0[k] = (n[k] << l[k]) * kPruneBlock;
    i1[k] = std::min(((n[k] + 1) << l[k]) * kPruneBlock, last);
    if (i1[k] >= N) i1[k] -= N;  // periodic: sample N is sample 0
    r[k] = s.capsule_radius_[static_cast<std::size_t>(s.capsule_offset_[l[k]] + n[k])];
  }
  const Real half = kPi * s.yaw_scale_, period = 2.0 * half;
  const __m128d vhalf = _mm_set1_pd(half), vmhalf = _mm_set1_pd(-half);
  const __m128d vperiod = _mm_set1_pd(period);
  auto wrap = [&](__m128d d) {  // Table::wrap_scaled in both lanes
    const __m128d over = _mm_and_pd(_mm_cmpgt_pd(d, vhalf), vperiod);
    const __m128d under = _mm_and_pd(_mm_cmple_pd(d, vmhalf), vperiod);
    return _mm_add_pd(_mm_sub_pd(d, over), under);
  };
  const Real* row = Table::row(s, 7);
  const __m128d a7 = _mm_set_pd(row[i0[1]], row[i0[0]]);
  const __m128d dy = wrap(_mm_sub_pd(_mm_set_pd(row[i1[1]], row[i1[0]]), a7));
  const __m128d ey = wrap(_mm_sub_pd(_mm_set1_pd(q.psi), a7));
  __m128d ed = _mm_mul_pd(ey, dy), dd = _mm_mul_pd(dy, dy), ee = _mm_mul_pd(ey, ey);
  row = Table::row(s, 0);
  const std::size_t stride = static_cast<std::size_t>(s.table_stride_);
  for (int k = 0; k < 6; ++k, row += stride) {
    const __m128d a = _mm_set_pd(row[i0[1]], row[i0[0]]);
    const __m128d e = _mm_sub_pd(_mm_set1_pd(q.q[k]), a);
    const __m128d d = _mm_sub_pd(_mm_set_pd(row[i1[1]], row[i1[0]]), a);
    ed = _mm_add_pd(ed, _mm_mul_pd(e, d));
    dd = _mm_add_pd(dd, _mm_mul_pd(d, d));
    ee = _mm_add_pd(ee, _mm_mul_pd(e, e));
  }
  // As capsule_near: d = 0 gives ed = 0, so t = 0 there.
  const __m128d t =
      _mm_min_pd(_mm_max_pd(_mm_div_pd(ed, _mm_max_pd(dd, _mm_set1_pd(kTiny))), _mm_setzero_pd()),
                 _mm_set1_pd(1.0));
  const __m128d gap2 =
      _mm_sub_pd(ee, _mm_mul_pd(t, _mm_sub_pd(_mm_add_pd(ed, ed), _mm_mul_pd(t, dd))));
  const __m128d need = _mm_add_pd(_mm_set_pd(r[1], r[0]), _mm_set1_pd(reach));
  const __m128d abs_mask = _mm_castsi128_pd(_mm_set1_epi64x(0x7fffffffffffffffLL));
  const __m128d slack =
      _mm_mul_pd(_mm_set1_pd(32.0 * kEps),
                 _mm_add_pd(_mm_add_pd(ee, dd), _mm_mul_pd(vhalf, _mm_and_pd(ey, abs_mask))));
  const __m128d far_gap = _mm_cmpge_pd(gap2, _mm_add_pd(_mm_mul_pd(need, need), slack));
  const __m128d far_turn = _mm_cmpge_pd(
      _mm_sub_pd(_mm_set1_pd(half * (1.0 - 16.0 * kEps)), _mm_and_pd(dy, abs_mask)), need);
  const int far = _mm_movemask_pd(_mm_and_pd(far_gap, far_turn));
  near[0] = (far & 1) == 0;
  near[1] = (far & 2) == 0;
#else
  near[0] = capsule_near(s, q, l[0], n[0], reach);
  near[1] = capsule_near(s, q, l[1], n[1], reach);
#endif
}

bool BranchAndBound::certify_blocks(const Projector& s, const Vec7& z, const Table::Query& q,
                                    const Solve& answer, int& evaluations,
                                    const std::array<std::uint16_t, 2 * kCompetitorRuns>& runs,
                                    int count, int cap, Real slack) noexcept {
  const int blocks = static_cast<int>(s.bound_block_radius_.size());
  count = std::min(std::max(count, 0), kCompetitorRuns);
  // The search over the blocks themselves (all of them, or those whose capsules are near).
  auto search_blocks = [&](const int* list, int n_list) {
    Solve best = answer;
    Search search{s, z, best, evaluations};
    search.cap = cap;
    search.slack = slack;
    search.window_of = &answer;
    search.stop_on_better = true;
    if (s.yaw_coupled_)
      search.set_tolerance();
    else
      search.set_tolerance(q);
    if (!(search.abs < kInf)) return false;
    if (!(search.threshold > 0.0)) return true;  // nothing is better by more than the tolerance
    if (list != nullptr) {
      for (int k = 0; k < n_list && !search.capped; ++k) search.block(q, list[k], -kInf);
    } else {
      for (int r = 0; r < 2 * count && !search.capped; r += 2)
        for (int b = runs[r]; b < std::min<int>(runs[r + 1], blocks) && !search.capped; ++b)
          search.block(q, b, -kInf);
    }
    return !search.capped && !(best.p.cost < answer.p.cost);
  };
  if (s.capsule_radius_.empty() || s.yaw_coupled_) return search_blocks(nullptr, 0);
  // The threshold as Search::set_tolerance(q) has it.
  const Real rel = std::max(s.options_.hysteresis, kProjectionRelativeTolerance);
  Real q2 = q.psi * q.psi;
  for (Real x : q.q) q2 += x * x;
  const Real abs = kProjectionAbsoluteTolerance * (1.0 + q2);
  const Real threshold = answer.p.cost - rel * answer.p.cost - abs - slack;
  if (!(abs < kInf)) return false;
  if (!(threshold > 0.0)) return true;  // nothing is better by more than the tolerance
  // The runs as the largest aligned spans that fit, then their capsules two at a time, down
  // to the blocks whose capsules may be near: those the block bounds check.
  const Real reach = std::sqrt(threshold);
  constexpr int kStack = 64;
  int l[kStack], n[kStack], top = 0;
  int near_blocks[kStack], n_near = 0;
  for (int r = 0; r < 2 * count; r += 2) {
    int b = runs[static_cast<std::size_t>(r)];
    const int e = std::min<int>(runs[static_cast<std::size_t>(r + 1)], blocks);
    while (b < e) {
      int k = 0;
      while (k + 1 < kCapsuleLevels && (b & ((2 << k) - 1)) == 0 && b + (2 << k) <= e) ++k;
      if (top == kStack) return false;  // cannot happen: 16 blocks at most
      l[top] = k;
      n[top++] = b >> k;
      b += 1 << k;
    }
  }
  while (top > 0) {
    const int take = top >= 2 ? 2 : 1;
    top -= take;
    bool near[2];
    if (take == 2)
      capsules_near(s, q, l + top, n + top, reach, near);
    else
      near[0] = capsule_near(s, q, l[top], n[top], reach);
    const int nl[2] = {l[top], take == 2 ? l[top + 1] : 0};
    const int nn[2] = {n[top], take == 2 ? n[top + 1] : 0};
    for (int k = 0; k < take; ++k) {
      if (!near[k]) continue;
      if (nl[k] == 0) {
        if (n_near == kStack) return false;
        near_blocks[n_near++] = nn[k];
        continue;
      }
      if (top + 2 > kStack) return false;
      l[top] = l[top + 1] = nl[k] - 1;
      n[top] = 2 * nn[k];
      n[top + 1] = 2 * nn[k] + 1;
      top += 2;
    }
  }
  return n_near == 0 || search_blocks(near_blocks, n_near);
}

}  // namespace projection
}  // namespace MANREG_ABI
}  // namespace manreg
