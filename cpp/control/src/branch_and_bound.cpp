// The branch-and-bound's search over the table intervals (bounds: branch_and_bound.hpp).
#include "branch_and_bound.hpp"

#include "manreg/real.hpp"
#include "projection_refine.hpp"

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
  // A window [window_a, window_b] known to hold no point better than best (empty: a >= b).
  Real window_a = 0.0, window_b = 0.0;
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

  // A point better by rounding alone (a bisection midpoint beside the polished critical
  // point, its tau up to sqrt(eps c / H) away) does not replace the best: kTieFloor <= rel,
  // so the threshold, and with it the certificate, is unchanged.
  void offer(const Point& p, ProjectionStatus status) noexcept {
    if (!(p.cost < best.p.cost - kTieFloor * best.p.cost - slack)) return;
    best.p = p;
    best.status = status;
    threshold = best.p.cost - rel * best.p.cost - abs - slack;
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

bool BranchAndBound::certify_blocks(const Projector& s, const Vec7& z, const Table::Query& q,
                                    Solve& best, int& evaluations,
                                    const std::array<std::uint16_t, 2 * kCompetitorRuns>& runs,
                                    int cap, Real a, Real b, Real slack) noexcept {
  Search search{s, z, best, evaluations};
  search.cap = cap;
  search.slack = slack;
  search.window_a = a;
  search.window_b = b;
  search.set_tolerance();
  if (!(search.abs < kInf)) return false;
  if (!(search.threshold > 0.0)) return true;  // nothing is better by more than the tolerance
  const int blocks = static_cast<int>(s.bound_block_radius_.size());
  for (int r = 0; r < 2 * kCompetitorRuns && !search.capped; r += 2)
    for (int b = runs[r]; b < std::min<int>(runs[r + 1], blocks) && !search.capped; ++b)
      search.block(q, b, -kInf);
  return !search.capped;
}

}  // namespace projection
}  // namespace MANREG_ABI
}  // namespace manreg
