// The sample table's scans and build steps (layout and kernel: projection_table.hpp).
#include "projection_table.hpp"

#include <Eigen/Cholesky>
#include <cmath>
#include <cstdint>
#include <string_view>

#include "manreg/real.hpp"
#include "projection_tube.hpp"
#include "require.hpp"

#if !defined(MANREG_COMPACT_NUMBERS)
#include <Eigen/Eigenvalues>
#endif

namespace manreg {
inline namespace MANREG_ABI {
namespace projection {

// Per block a branch-free min/max first; the serial local-minimum pass runs only in blocks
// whose minimum could enter the candidate list (below its worst entry).
template <bool kCoupled>
void Table::scan(const Projector& s, const Query& q, Scan& r) noexcept {
  const int N = s.table_size_;
  const bool periodic = s.trajectory_.periodic();
  Real buf[kBlock];
  Real prev1 = periodic ? sample_cost(s, q, N - 1) : kInf;  // c(-1)
  Real prev2 = kInf;
  Real first = kInf;
  Real worst = kInf;
  for (int begin = 0; begin < N; begin += kBlock) {
    const int n = std::min(kBlock, N - begin);
    const Real lo = block_into_scan<kCoupled>(s, q, begin, n, buf, r);
    if (begin == 0) first = buf[0];
    // prev1 (sample begin + k - 1) is a local minimum of the sampled cost.
    if (prev1 < worst && prev1 <= prev2 && prev1 < buf[0] && begin > 0)
      insert(r, prev1, begin - 1, worst);
    if (lo < worst && n >= 2) {
      // Sample begin: its left neighbour is the previous block's last.
      if (buf[0] < worst && buf[0] <= prev1 && buf[0] < buf[1]) insert(r, buf[0], begin, worst);
      int k = 1;
#if defined(MANREG_TABLE_SSE2)
      // Samples 1 .. n - 2: a SIMD mask of local minima, then only its set bits.
      for (; k + 2 <= n - 1; k += 2) {
        const __m128d c = _mm_loadu_pd(buf + k);
        const __m128d m = _mm_and_pd(_mm_cmple_pd(c, _mm_loadu_pd(buf + k - 1)),
                                     _mm_cmplt_pd(c, _mm_loadu_pd(buf + k + 1)));
        const int bits = _mm_movemask_pd(_mm_and_pd(m, _mm_cmplt_pd(c, _mm_set1_pd(worst))));
        if (bits == 0) continue;
        for (int j = 0; j < 2; ++j) {
          const Real cj = buf[k + j];
          if ((bits >> j & 1) && cj < worst) insert(r, cj, begin + k + j, worst);
        }
      }
#endif
      for (; k < n - 1; ++k) {
        const Real c = buf[k];
        if (c < worst && c <= buf[k - 1] && c < buf[k + 1]) insert(r, c, begin + k, worst);
      }
      prev2 = buf[n - 2];
      prev1 = buf[n - 1];
    } else {
      // No sample of this block can enter the list; keep the last two for the next block.
      prev2 = n >= 2 ? buf[n - 2] : prev1;
      prev1 = buf[n - 1];
    }
  }
  const Real after = periodic ? first : kInf;
  if (prev1 < worst && prev1 <= prev2 && prev1 < after) insert(r, prev1, N - 1, worst);
  if (r.count == 0) insert(r, r.min_cost, r.argmin, worst);  // a plateau
}

template void Table::scan<false>(const Projector&, const Query&, Scan&) noexcept;
template void Table::scan<true>(const Projector&, const Query&, Scan&) noexcept;

// The scan with pruning (P without yaw coupling: the whitened cost is then the squared
// distance of a product metric, R^6 x a circle, so the triangle inequality holds). The
// samples of block b (kPruneBlock of them) lie within bound_block_radius_[b] of its anchor
// sample (Table::anchor), those of group g (kPruneGroup blocks) within bound_group_radius_[g]
// of its anchor, so each cost there is at least (sqrt(c_anchor) - radius)^2. A group or block
// is skipped when that bound exceeds the cutoff: the best anchor cost seen plus every
// margin project_global applies (`extra`: its branch hysteresis), so none of its samples
// could be polished, tie, be held or be the minimum. Skipped parts add their bound to
// max_cost, which keeps the flatness test right.
void Table::scan_pruned(const Projector& s, const Query& q, Real extra, Scan& r) noexcept {
  const int N = s.table_size_;
  const bool periodic = s.trajectory_.periodic();
  r.kept_all = false;
  const int groups = static_cast<int>(s.bound_group_radius_.size());
  const int blocks = static_cast<int>(s.bound_block_radius_.size());
  constexpr int kGroupSamples = kPruneBlock * kPruneGroup;
  // The first groups' bounds are kept from the first pass (each is needed three times).
  constexpr int kKeptGroups = 64;
  Real group_gap[kKeptGroups];
  auto group_gap_of = [&](int g, Real anchor_cost) {
    return std::sqrt(anchor_cost) - s.bound_group_radius_[static_cast<std::size_t>(g)];
  };
  auto group_below = [&](int g) {
    return g < kKeptGroups
               ? group_gap[g]
               : group_gap_of(g, sample_cost(s, q, anchor(s, g * kGroupSamples, kGroupSamples)));
  };
  auto block_below = [&](int b) {
    return std::sqrt(sample_cost(s, q, anchor(s, b * kPruneBlock, kPruneBlock))) -
           s.bound_block_radius_[static_cast<std::size_t>(b)];
  };
  // An upper bound on the minimum: anchor samples of the groups, then of the blocks in
  // the groups that the first cutoff keeps.
  Real best = kInf;
  for (int g = 0; g < groups; ++g) {
    const Real c = sample_cost(s, q, anchor(s, g * kGroupSamples, kGroupSamples));
    if (g < kKeptGroups) group_gap[g] = group_gap_of(g, c);
    best = std::min(best, c);
  }
  Real cutoff = std::sqrt(prune_cutoff(s, best, extra));
  for (int g = 0; g < groups; ++g) {
    if (group_below(g) > cutoff) continue;
    for (int b = g * kPruneGroup; b < std::min((g + 1) * kPruneGroup, blocks); ++b)
      best = std::min(best, sample_cost(s, q, anchor(s, b * kPruneBlock, kPruneBlock)));
  }
  cutoff = std::sqrt(prune_cutoff(s, best, extra));

  auto cost_at = [&](long i) {
    if (periodic) return sample_cost(s, q, static_cast<int>(((i % N) + N) % N));
    return i < 0 || i >= N ? kInf : sample_cost(s, q, static_cast<int>(i));
  };
  Real buf[kPruneBlock];
  Real worst = kInf;
  for (int g = 0; g < groups; ++g) {
    const Real gb = group_below(g);
    if (gb > cutoff) {
      r.max_cost = std::max(r.max_cost, gb * gb);
      continue;
    }
    for (int b = g * kPruneGroup; b < std::min((g + 1) * kPruneGroup, blocks); ++b) {
      const Real bb = block_below(b);
      if (bb > cutoff) {
        r.max_cost = std::max(r.max_cost, bb * bb);
        continue;
      }
      const int begin = b * kPruneBlock;
      const int n = std::min(kPruneBlock, N - begin);
      const Real lo = block_into_scan<false>(s, q, begin, n, buf, r);
      if (r.kept_count < Scan::kMaxKept) {
        r.kept[r.kept_count] = b;
        r.kept_min[r.kept_count] = lo;
        ++r.kept_count;
      } else {
        r.kept_all = true;
      }
      if (!(lo < worst)) continue;
      for (int k = 0; k < n; ++k) {
        const Real c = buf[k];
        if (!(c < worst)) continue;
        const Real left = k > 0 ? buf[k - 1] : cost_at(static_cast<long>(begin) - 1);
        const Real right = k + 1 < n ? buf[k + 1] : cost_at(static_cast<long>(begin) + n);
        if (c <= left && c < right) insert(r, c, begin + k, worst);
      }
    }
  }
  if (r.count == 0) insert(r, r.min_cost, r.argmin, worst);  // a plateau
}

Real min_eigenvalue(Mat7 a) noexcept {
  // Each rotation zeroes a(p, q) (Numerical Recipes' jacobi): a -> J^T a J, t = tan of the
  // angle, the smaller root. The off-diagonal sum falls quadratically once small.
  for (int sweep = 0; sweep < 50; ++sweep) {
    Real off = 0.0;
    for (int p = 0; p < 7; ++p)
      for (int q = p + 1; q < 7; ++q) off += a(p, q) * a(p, q);
    if (!(off > 0.0)) break;
    for (int p = 0; p < 7; ++p)
      for (int q = p + 1; q < 7; ++q) {
        if (a(p, q) == 0.0) continue;
        const Real theta = (a(q, q) - a(p, p)) / (2.0 * a(p, q));
        const Real t =
            (theta >= 0.0 ? 1.0 : -1.0) / (std::abs(theta) + std::sqrt(theta * theta + 1.0));
        const Real c = 1.0 / std::sqrt(t * t + 1.0), s = t * c;
        for (int k = 0; k < 7; ++k) {  // columns p, q
          const Real kp = a(k, p), kq = a(k, q);
          a(k, p) = c * kp - s * kq;
          a(k, q) = s * kp + c * kq;
        }
        for (int k = 0; k < 7; ++k) {  // rows p, q
          const Real pk = a(p, k), qk = a(q, k);
          a(p, k) = c * pk - s * qk;
          a(q, k) = s * pk + c * qk;
        }
      }
  }
  return a.diagonal().minCoeff();
}

}  // namespace projection

// ------------------------------------------------------------------------------ build steps

using projection::kAutoTableSize;
using projection::kAutoWarmWindow;
using projection::kInf;
using projection::kPruneBlock;
using projection::kPruneGroup;
using projection::Table;

Vec7 Projector::whiten(const Vec7& d) const {
  Vec7 out;
  const Eigen::Matrix<Real, 6, 1> pv = d.head<6>();
  out.head<6>() = scan_U_ * pv;
  out(6) = yaw_scale_ * d(zi::psi) + yaw_coupling_.dot(pv);
  return out;
}

ConfigError Projector::check(const Trajectory& trajectory, const Mat7& P,
                             const ProjectorOptions& options) noexcept {
  const ConfigError bad = options.check();
  if (!bad.ok()) return bad;
  if (!P.allFinite())
    return detail::error("Projector: P (sum of entries)", P.sum(), "P must be finite");
  const Real scale = P.cwiseAbs().maxCoeff();
  const Real asymmetry = (P - P.transpose()).cwiseAbs().maxCoeff();
  if (asymmetry > by_scalar(1e-9, 1e-5f) * scale) {
    detail::Message field;
    field << "Projector: max |P - P^T| (max |P| = " << detail::Fixed{scale, 6} << ")";
    return detail::error(field.view(), asymmetry, "P must be symmetric");
  }
  const Mat7 S = 0.5 * (P + P.transpose());
  const Eigen::LLT<Mat7> llt(S);
  if (llt.info() != Eigen::Success || !(Mat7(llt.matrixU()).diagonal().minCoeff() > 0.0))
    return detail::error("Projector: min eigenvalue of P",
#if defined(MANREG_COMPACT_NUMBERS)
                         projection::min_eigenvalue(S),
#else
                         S.selfadjointView<Eigen::Lower>().eigenvalues().minCoeff(),
#endif
                         "P must be positive definite (Cholesky failed)");
  const Real p_yaw = S(zi::psi, zi::psi);
  const Eigen::Matrix<Real, 6, 1> cross = S.block<6, 1>(0, zi::psi);
  const Eigen::Matrix<Real, 6, 6> schur =
      S.topLeftCorner<6, 6>() - cross * cross.transpose() / p_yaw;
  if (Eigen::LLT<Eigen::Matrix<Real, 6, 6>>(schur).info() != Eigen::Success)
    return detail::error("Projector: P_psipsi", p_yaw,
                         "P must be positive definite (Schur complement)");
  const Real T = trajectory.duration();
  if (!(T > 0.0 && std::isfinite(T)))
    return detail::error("Projector: trajectory duration", T, "must be positive and finite");
  return {};
}

void Projector::build_metric(const Mat7& P) {
  P_ = 0.5 * (P + P.transpose());
  const Eigen::LLT<Mat7> llt(P_);
  W_ = llt.matrixU();

  // Split off yaw so that its wrapped error enters one channel.
  const Real p_yaw = P_(zi::psi, zi::psi);
  const Eigen::Matrix<Real, 6, 1> cross = P_.block<6, 1>(0, zi::psi);
  const Eigen::Matrix<Real, 6, 6> schur =
      P_.topLeftCorner<6, 6>() - cross * cross.transpose() / p_yaw;
  const Eigen::LLT<Eigen::Matrix<Real, 6, 6>> llt6(schur);
  scan_U_ = llt6.matrixU();
  yaw_scale_ = std::sqrt(p_yaw);
  yaw_coupling_ = cross / yaw_scale_;  // s b with b = cross / p_yaw
  yaw_coupled_ = (cross.array() != 0.0).any();
  axis_blocks_ = true;
  for (int i = 0; i < 7; ++i)
    for (int j = 0; j < 7; ++j)
      if (P_(i, j) != 0.0 && i != j && !(i < 6 && j < 6 && i % 3 == j % 3)) axis_blocks_ = false;
  for (int a = 0; a < 3; ++a) {
    block_pp_[a] = P_(a, a);
    block_pv_[a] = P_(a, a + 3);  // = P_(a + 3, a): symmetrized above
    block_vv_[a] = P_(a + 3, a + 3);
  }
  block_yy_ = P_(6, 6);
}

void Projector::find_knots() {
  const Real T = trajectory_.duration();
  if (trajectory_.kind() == Trajectory::Kind::piecewise_polynomial) {
    // Only where the state jumps (by more than rounding): a kink alone is found by bisection.
    auto jumps = [&](Real knot, Real before) {
      Vec7 d = trajectory_.state(knot) - trajectory_.state(before);
      d(zi::psi) = wrap_angle(d(zi::psi));
      return (W_ * d).norm() >
             by_scalar(1e-12, 1e-5f) * (1.0 + (W_ * trajectory_.state(knot)).norm());
    };
    Real b = 0.0;  // summed like the trajectory's own breaks
    const auto& durations = trajectory_.piece_durations();
    if (trajectory_.periodic() && jumps(0.0, std::nextafter(T, 0.0))) knots_.push_back(0.0);
    for (std::size_t i = 0; i + 1 < durations.size(); ++i) {
      b += durations[i];
      if (jumps(b, std::nextafter(b, 0.0))) knots_.push_back(b);
    }
    if (trajectory_.periodic() && !knots_.empty() && knots_.front() == 0.0) knots_.push_back(T);
  }
}

void Projector::size_table() {
  const Real T = trajectory_.duration();
  const bool periodic = trajectory_.periodic();
  const int N = options_.table_size > 0 ? options_.table_size : kAutoTableSize;
  table_size_ = N;
  spacing_ = periodic ? T / N : T / (N - 1);
  table_stride_ = (N + 7) / 8 * 8;
  // The scan's SSE2 aligned loads need 16-byte rows: AlignedAllocator gives them on any heap.
  table_.assign(static_cast<std::size_t>(8) * table_stride_, 0.0);
  // Auto: at least a few 100 Hz control periods, which is how far the answer moves.
  warm_window_ = options_.warm_window > 0.0 ? options_.warm_window
                                            : std::max<Real>(4.0 * spacing_, kAutoWarmWindow);
  if (periodic) warm_window_ = std::min<Real>(warm_window_, 0.5 * T);
}

MemoryUse Projector::memory(const Trajectory& trajectory, int table_size) noexcept {
  constexpr std::size_t d = sizeof(Real);
  const bool periodic = trajectory.periodic();
  const int N = table_size > 0 ? table_size : kAutoTableSize;
  MemoryUse use;
  // The trajectory's own copy (piecewise polynomials only).
  const std::size_t pieces = trajectory.piece_durations().size();
  use += memory_block(pieces, d);
  use += memory_block(pieces == 0 ? 0 : pieces + 1, d);
  use += memory_block(trajectory.piece_coefficients().size(), d);
  // size_table: 8 rows of the stride, and AlignedAllocator's room to align them.
  const std::size_t stride = static_cast<std::size_t>(N + 7) / 8 * 8;
  use += MemoryUse{8 * stride * d + 15 + sizeof(void*), 1};
  // bound_intervals: speed, acceleration, minimum speed, yaw rate per interval.
  for (int k = 0; k < 4; ++k) use += memory_block(static_cast<std::size_t>(N), d);
  // bound_blocks: radius, speed, acceleration, yaw rate, third derivative, z_d'' jumps per
  // block; radius per group.
  const std::size_t blocks = static_cast<std::size_t>((N + kPruneBlock - 1) / kPruneBlock);
  const std::size_t groups =
      static_cast<std::size_t>((N + kPruneBlock * kPruneGroup - 1) / (kPruneBlock * kPruneGroup));
  for (int k = 0; k < 6; ++k) use += memory_block(blocks, d);
  use += memory_block(groups, d);
  // build_tube: far_cost_, competitor_cost_ and competitor_blocks_ on the tube grid.
  const int far_stride = (N + projection::kMaxFarSamples - 1) / projection::kMaxFarSamples;
  const int M = periodic ? N / far_stride : (N - 1) / far_stride + 1;
  use += memory_block(static_cast<std::size_t>(M), d);
  use += memory_block(static_cast<std::size_t>(M), d);
  use += memory_block(static_cast<std::size_t>(M),
                      sizeof(std::array<std::uint16_t, 2 * projection::kCompetitorRuns>));
  use += memory_block(static_cast<std::size_t>(M),
                      sizeof(std::array<std::uint8_t, projection::kCompetitorRuns - 1>));
  // bound_capsules: the competitor blocks' capsules.
  if (projection::competitor_runs_possible(N))
    use += memory_block(
        static_cast<std::size_t>(projection::capsule_count(static_cast<int>(blocks))), d);
  // find_knots (push_back: a power-of-two capacity) and knot_jump_, at most a knot per
  // piece boundary (periodic: with 0 and T).
  if (trajectory.kind() == Trajectory::Kind::piecewise_polynomial) {
    const std::size_t knots = pieces - 1 + (periodic ? 2 : 0);
    std::size_t capacity = knots == 0 ? 0 : 1;
    while (capacity < knots) capacity *= 2;
    use += memory_block(capacity, d);
    use += memory_block(knots, d);
  }
  return use;
}

projection::SampleJets Projector::fill_samples() {
  const int N = table_size_;
  projection::SampleJets jets;
  std::vector<Vec7>& tangent = jets.tangent;
  std::vector<Real>& yaw = jets.yaw;
  tangent.resize(static_cast<std::size_t>(N));
  yaw.resize(static_cast<std::size_t>(N));
  Real rho = kInf;
  Real max_speed2 = 0.0, max_accel2 = 0.0;
  StateJet jet;
  for (int i = 0; i < N; ++i) {
    trajectory_.evaluate_state(Table::sample_tau(*this, i), jet);
    const Eigen::Matrix<Real, 6, 1> pv = jet.z.head<6>();
    const Eigen::Matrix<Real, 6, 1> u = scan_U_ * pv;
    for (int r = 0; r < 6; ++r) table_[static_cast<std::size_t>(r) * table_stride_ + i] = u(r);
    table_[6 * static_cast<std::size_t>(table_stride_) + i] = yaw_coupling_.dot(pv);
    table_[7 * static_cast<std::size_t>(table_stride_) + i] =
        yaw_scale_ * wrap_angle(jet.z(zi::psi));
    yaw[static_cast<std::size_t>(i)] =
        i == 0 ? jet.z(zi::psi)
               : yaw[static_cast<std::size_t>(i - 1)] +
                     wrap_angle(jet.z(zi::psi) - yaw[static_cast<std::size_t>(i - 1)]);
    tangent[static_cast<std::size_t>(i)] = whiten(jet.dz);
    const Vec7 wa = whiten(jet.ddz);
    const Real v2 = tangent[static_cast<std::size_t>(i)].squaredNorm();
    const Real a2 = wa.squaredNorm();
    const Real va = tangent[static_cast<std::size_t>(i)].dot(wa);
    max_speed2 = std::max(max_speed2, v2);
    max_accel2 = std::max(max_accel2, a2);
    // Radius of curvature ||c'||^3 / ||c' ^ c''|| of the whitened curve c = W z_d.
    const Real wedge2 = v2 * a2 - va * va;
    if (std::sqrt(v2) > options_.degenerate_speed && v2 > 0.0 && wedge2 > 0.0)
      rho = std::min(rho, v2 * std::sqrt(v2) / std::sqrt(wedge2));
  }
  max_speed_ = std::sqrt(max_speed2);
  max_accel_ = std::sqrt(max_accel2);
  jets.rho = rho;
  return jets;
}

void Projector::bound_intervals() {
  const bool periodic = trajectory_.periodic();
  const Real T = trajectory_.duration();
  const int N = table_size_;
  StateJet jet;
  // Per table interval: bounds on ||z_d'||_P, ||z_d''||_P and s |psi_d'| across it, from
  // points at most T / 8000 apart (at least 5 per interval; 25 % spare on the acceleration,
  // and the speed between points moves by at most the acceleration times half their gap).
  const int intervals = periodic ? N : N - 1;
  const int sub = 4 * std::max(1, static_cast<int>(std::ceil(spacing_ * kAutoTableSize / T -
                                                             by_scalar(1e-9, 1e-4f))));
  const Real step = spacing_ / sub;
  interval_speed_.assign(static_cast<std::size_t>(N), 0.0);
  interval_accel_.assign(static_cast<std::size_t>(N), 0.0);
  interval_min_speed_.assign(static_cast<std::size_t>(N), 0.0);
  interval_yaw_rate_.assign(static_cast<std::size_t>(N), 0.0);
  interval_jerk_.assign(static_cast<std::size_t>(N), 0.0);
  for (int k = 0; k < intervals; ++k) {
    Real v = 0.0, a = 0.0, v_min = kInf, y = 0.0, y_accel = 0.0, jerk = 0.0;
    const Real t0 = Table::sample_tau(*this, k);
    Vec7 prev_ddz = Vec7::Zero();
    for (int j = 0; j <= sub; ++j) {
      trajectory_.evaluate_state(std::min(t0 + j * step, periodic ? kInf : T), jet);
      const Real speed = whiten(jet.dz).norm();
      v = std::max(v, speed);
      v_min = std::min(v_min, speed);
      const Vec7 ddz = whiten(jet.ddz);
      a = std::max(a, ddz.norm());
      if (j > 0) jerk = std::max(jerk, (ddz - prev_ddz).norm() / step);
      prev_ddz = ddz;
      y = std::max(y, yaw_scale_ * std::abs(jet.dz(zi::psi)));
      y_accel = std::max(y_accel, yaw_scale_ * std::abs(jet.ddz(zi::psi)));
    }
    a *= 1.25;
    // The third derivative from the differences of the second (a knot inside makes it large,
    // never small), with the same 25 % spare.
    interval_jerk_[static_cast<std::size_t>(k)] = 1.25 * jerk;
    interval_accel_[static_cast<std::size_t>(k)] = a;
    interval_speed_[static_cast<std::size_t>(k)] = v + 0.5 * a * step;
    interval_min_speed_[static_cast<std::size_t>(k)] = std::max(v_min - 0.5 * a * step, 0.0);
    interval_yaw_rate_[static_cast<std::size_t>(k)] = y + 0.5 * 1.25 * y_accel * step;
    max_yaw_rate_ =
        std::max(max_yaw_rate_, interval_yaw_rate_[static_cast<std::size_t>(k)] / yaw_scale_);
  }
}

void Projector::bound_blocks() {
  const bool periodic = trajectory_.periodic();
  const Real T = trajectory_.duration();
  const int N = table_size_;
  // Knot jumps and the branch-and-bound block radii, in the lattice distance (yaw modulo a
  // turn of the whitened yaw axis).
  const Real period = 2.0 * kPi * yaw_scale_;
  auto lattice = [&](const Vec7& x, const Vec7& y) {
    Vec7 d = whiten(x) - whiten(y);
    d(6) -= period * std::nearbyint(d(6) / period);
    return d.norm();
  };
  auto table_point = [&](int i) {  // whitened sample, yaw row as r7 + r6
    if (i >= N) i -= N;
    Vec7 out;
    for (int r = 0; r < 6; ++r) out(r) = table_[static_cast<std::size_t>(r) * table_stride_ + i];
    out(6) = table_[7 * static_cast<std::size_t>(table_stride_) + i] +
             table_[6 * static_cast<std::size_t>(table_stride_) + i];
    return out;
  };
  knot_jump_.assign(knots_.size(), 0.0);
  for (std::size_t i = 0; i < knots_.size(); ++i) {
    const Real k = knots_[i];
    const Real left = k > 0.0 ? std::nextafter(k, -kInf) : std::nextafter(T, -kInf);
    knot_jump_[i] =
        lattice(trajectory_.state(k), trajectory_.state(left)) * (1.0 + by_scalar(1e-9, 1e-4f));
  }
  const int intervals = periodic ? N : N - 1;
  std::vector<Real> jump_in(static_cast<std::size_t>(intervals), 0.0);  // summed over (a, b]
  for (std::size_t i = 0; i < knots_.size(); ++i) {
    int k = static_cast<int>(std::ceil(knots_[i] / spacing_)) - 1;
    k = std::min(std::max(k, 0), intervals - 1);
    // A knot on a sample belongs to the interval that ends there.
    while (k > 0 && Table::sample_tau(*this, k) >= knots_[i]) --k;
    while (k + 1 < intervals && Table::sample_tau(*this, k + 1) < knots_[i]) ++k;
    if (knots_[i] > 0.0) jump_in[static_cast<std::size_t>(k)] += knot_jump_[i];
  }
  max_interval_jump_ = 0.0;
  for (Real j : jump_in) max_interval_jump_ = std::max(max_interval_jump_, j);
  auto radius = [&](int first, int count) {
    const int end = std::max(std::min(first + count, intervals), first);
    const Vec7 c0 = table_point(Table::anchor(*this, first, count));
    Real r = 0.0, L = 0.0, J = 0.0;
    // Rounding: relative in the sums, and absolute in each evaluated point (a few ulps of
    // its size, which in float is not small beside a radius).
    const Real rounding = by_scalar(0.0, 64 * kEps) * (1.0 + c0.norm());
    for (int i = first; i <= end; ++i) {
      Vec7 d = table_point(i) - c0;
      d(6) -= period * std::nearbyint(d(6) / period);
      r = std::max(r, d.norm());
    }
    for (int k = first; k < end; ++k) {
      L = std::max(L, interval_speed_[static_cast<std::size_t>(k)]);
      J += jump_in[static_cast<std::size_t>(k)];
    }
    // A curve point is within L h / 2 (plus the jumps between) of a sample on its side.
    return (r + 0.5 * L * spacing_ + J) * (1.0 + by_scalar(1e-12, 1e-4f)) + rounding + kTiny;
  };
  // Counted in samples (the pruned scan's blocks): a last block may hold no interval.
  const int blocks = (N + kPruneBlock - 1) / kPruneBlock;
  const int groups = (N + kPruneBlock * kPruneGroup - 1) / (kPruneBlock * kPruneGroup);
  bound_block_radius_.resize(static_cast<std::size_t>(blocks));
  bound_block_speed_.assign(static_cast<std::size_t>(blocks), 0.0);
  bound_block_accel_.assign(static_cast<std::size_t>(blocks), 0.0);
  bound_block_yaw_rate_.assign(static_cast<std::size_t>(blocks), 0.0);
  bound_block_jerk_.assign(static_cast<std::size_t>(blocks), 0.0);
  for (int k = 0; k < intervals; ++k) {
    const std::size_t b = static_cast<std::size_t>(k / kPruneBlock),
                      kk = static_cast<std::size_t>(k);
    bound_block_speed_[b] = std::max(bound_block_speed_[b], interval_speed_[kk]);
    bound_block_accel_[b] = std::max(bound_block_accel_[b], interval_accel_[kk]);
    bound_block_yaw_rate_[b] = std::max(bound_block_yaw_rate_[b], interval_yaw_rate_[kk]);
    bound_block_jerk_[b] = std::max(bound_block_jerk_[b], interval_jerk_[kk]);
  }
  std::vector<Real>().swap(interval_jerk_);  // only the block maxima are used
  // The jumps of z_d'' at piece boundaries (where the state is continuous: not knots), summed
  // per block (a boundary on a block's edge in both blocks).
  bound_block_accel_jump_.assign(static_cast<std::size_t>(blocks), 0.0);
  if (trajectory_.kind() == Trajectory::Kind::piecewise_polynomial) {
    StateJet after, before;
    Real b = 0.0;  // summed like the trajectory's own breaks
    const auto& durations = trajectory_.piece_durations();
    for (std::size_t i = 0; i + 1 < durations.size(); ++i) {
      b += durations[i];
      trajectory_.evaluate_state(b, after);
      trajectory_.evaluate_state(std::nextafter(b, -kInf), before);
      const Vec7 wa = whiten(after.ddz);
      const Real jump = (wa - whiten(before.ddz)).norm() * (1.0 + by_scalar(1e-9, 1e-4f)) +
                        by_scalar(1e-12, 1e-5f) * wa.norm();
      const int k = std::min(std::max(static_cast<int>(b / spacing_), 0), intervals - 1);
      for (int kk = std::max(k - 1, 0); kk <= std::min(k + 1, intervals - 1); ++kk)
        if (Table::sample_tau(*this, kk) <= b && b <= Table::sample_tau(*this, kk + 1))
          bound_block_accel_jump_[static_cast<std::size_t>(kk / kPruneBlock)] += jump;
    }
  }
  bound_group_radius_.resize(static_cast<std::size_t>(groups));
  for (int b = 0; b < blocks; ++b)
    bound_block_radius_[static_cast<std::size_t>(b)] = radius(b * kPruneBlock, kPruneBlock);
  for (int g = 0; g < groups; ++g)
    bound_group_radius_[static_cast<std::size_t>(g)] =
        radius(g * kPruneBlock * kPruneGroup, kPruneBlock * kPruneGroup);
}

}  // namespace MANREG_ABI
}  // namespace manreg
