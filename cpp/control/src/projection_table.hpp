// The projector's sample table: whitened samples of the curve (structure of arrays, see the
// layout in manreg/projection.hpp), their SIMD cost kernel, the plain and the pruned scan
// for the best local minima of the sampled cost, and the table's build steps.
#pragma once

#include <algorithm>
#include <cstddef>
#include <limits>
#include <vector>

#include "manreg/projection.hpp"
#include "manreg/real.hpp"

// The hand-written SSE2 kernels are for double (two lanes); a float build takes the plain
// loops (the Cortex-M4F has no SIMD for them).
#if defined(__SSE2__) && !defined(MANREG_CONTROL_FLOAT)
#define MANREG_TABLE_SSE2 1
#include <emmintrin.h>
#endif

// On the real-time path: small helpers that -O2 or a split into files would leave as calls.
#if defined(__GNUC__)
#define MANREG_PROJECTION_INLINE inline __attribute__((always_inline))
#else
#define MANREG_PROJECTION_INLINE inline
#endif

namespace manreg {
inline namespace MANREG_ABI {
namespace projection {

inline constexpr Real kInf = std::numeric_limits<Real>::infinity();
inline constexpr int kAutoTableSize = 2000;
inline constexpr Real kAutoWarmWindow = 0.05;  // s
inline constexpr int kMaxTableSize = 10'000'000;
inline constexpr int kBlock = 256;            // scan block, costs kept on the stack
inline constexpr int kMaxCandidates = 4;      // local minima of the table kept by the scan
inline constexpr int kPruneBlock = 16;        // samples per block of the pruned scan
inline constexpr int kPruneGroup = 16;        // blocks per group of the pruned scan
inline constexpr int kPolishIterations = 40;  // global mode is robustness first
// Relative cost differences below this are rounding, whatever the hysteresis option says.
inline constexpr Real kTieFloor = by_scalar(1e-12, 1e-5f);

struct Candidate {
  Real cost;
  int index;
};

// Samples' tangents and unwrapped yaw, kept from the table's build for the tube's.
struct SampleJets {
  std::vector<Vec7> tangent;  // whitened z_d'
  std::vector<Real> yaw;      // psi_d, unwrapped along the table
  Real rho = 0.0;             // min radius of curvature of the whitened curve
};

struct Table {
  // A query in the scan coordinates (see the table layout in the header).
  struct Query {
    Real q[6];  // U [p; v]
    Real qa;    // s b.[p; v]
    Real psi;   // s wrap(psi)
  };

  struct Scan {
    Candidate cand[kMaxCandidates];
    int count = 0;
    Real min_cost = kInf;
    Real max_cost = -kInf;
    int argmin = 0;
    // The pruned scan's kept blocks, for the branch-and-bound; when
    // kept_all, it scans every block itself.
    static constexpr int kMaxKept = 48;
    bool kept_all = true;
    int kept_count = 0;
    int kept[kMaxKept];
    Real kept_min[kMaxKept];  // the block's smallest sample cost
  };

  static Query prepare(const Projector& s, const Vec7& z) noexcept {
    Query out;
    const Eigen::Matrix<Real, 6, 1> pv = z.head<6>();
    Eigen::Map<Eigen::Matrix<Real, 6, 1>>(out.q) = s.scan_U_ * pv;
    out.qa = s.yaw_coupling_.dot(pv);
    out.psi = s.yaw_scale_ * wrap_angle(z(zi::psi));
    return out;
  }

  static const Real* row(const Projector& s, int r) noexcept {
    return s.table_.data() + static_cast<std::size_t>(r) * s.table_stride_;
  }

  // Yaw difference of two scaled angles in (-pi s, pi s], wrapped to the same range.
  static inline Real wrap_scaled(Real d, Real half, Real period) noexcept {
    d = d > half ? d - period : d;
    d = d <= -half ? d + period : d;
    return d;
  }

  // Costs of samples [begin, begin + n): the vectorizable inner loop of the global scan.
  template <bool kCoupled>
  static void block_costs(const Projector& s, const Query& q, int begin, int n,
                          Real* __restrict out) noexcept {
    const Real* __restrict r0 = row(s, 0) + begin;
    const Real* __restrict r1 = row(s, 1) + begin;
    const Real* __restrict r2 = row(s, 2) + begin;
    const Real* __restrict r3 = row(s, 3) + begin;
    const Real* __restrict r4 = row(s, 4) + begin;
    const Real* __restrict r5 = row(s, 5) + begin;
    const Real* __restrict r6 = row(s, 6) + begin;
    const Real* __restrict r7 = row(s, 7) + begin;
    const Real q0 = q.q[0], q1 = q.q[1], q2 = q.q[2], q3 = q.q[3], q4 = q.q[4], q5 = q.q[5];
    const Real qa = q.qa, psi = q.psi;
    const Real half = kPi * s.yaw_scale_, period = 2.0 * kPi * s.yaw_scale_;
    int i = 0;
#if defined(MANREG_TABLE_SSE2) && !defined(__AVX2__)
    // By hand: GCC keeps the wrap's branches (no if-conversion under -ftrapping-math).
    // Wider targets (MANREG_NATIVE) vectorize the plain loop below with masks. Aligned
    // loads (rows start 16-byte aligned, blocks at even samples) fold into the subtractions.
    {
      const __m128d vq0 = _mm_set1_pd(q0), vq1 = _mm_set1_pd(q1), vq2 = _mm_set1_pd(q2);
      const __m128d vq3 = _mm_set1_pd(q3), vq4 = _mm_set1_pd(q4), vq5 = _mm_set1_pd(q5);
      const __m128d vqa = _mm_set1_pd(qa), vpsi = _mm_set1_pd(psi);
      const __m128d vhalf = _mm_set1_pd(half), vmhalf = _mm_set1_pd(-half);
      const __m128d vperiod = _mm_set1_pd(period);
      for (; i + 2 <= n; i += 2) {
        __m128d d = _mm_sub_pd(vq0, _mm_load_pd(r0 + i));
        __m128d acc = _mm_mul_pd(d, d);
        d = _mm_sub_pd(vq1, _mm_load_pd(r1 + i));
        acc = _mm_add_pd(acc, _mm_mul_pd(d, d));
        d = _mm_sub_pd(vq2, _mm_load_pd(r2 + i));
        acc = _mm_add_pd(acc, _mm_mul_pd(d, d));
        d = _mm_sub_pd(vq3, _mm_load_pd(r3 + i));
        acc = _mm_add_pd(acc, _mm_mul_pd(d, d));
        d = _mm_sub_pd(vq4, _mm_load_pd(r4 + i));
        acc = _mm_add_pd(acc, _mm_mul_pd(d, d));
        d = _mm_sub_pd(vq5, _mm_load_pd(r5 + i));
        acc = _mm_add_pd(acc, _mm_mul_pd(d, d));
        __m128d dy = _mm_sub_pd(vpsi, _mm_load_pd(r7 + i));
        const __m128d over = _mm_and_pd(_mm_cmpgt_pd(dy, vhalf), vperiod);
        const __m128d under = _mm_and_pd(_mm_cmple_pd(dy, vmhalf), vperiod);
        dy = _mm_add_pd(_mm_sub_pd(dy, over), under);
        if constexpr (kCoupled) dy = _mm_add_pd(dy, _mm_sub_pd(vqa, _mm_load_pd(r6 + i)));
        acc = _mm_add_pd(acc, _mm_mul_pd(dy, dy));
        _mm_storeu_pd(out + i, acc);
      }
      (void)vqa;
    }
#endif
    for (; i < n; ++i) {
      const Real d0 = q0 - r0[i], d1 = q1 - r1[i], d2 = q2 - r2[i];
      const Real d3 = q3 - r3[i], d4 = q4 - r4[i], d5 = q5 - r5[i];
      Real dy = psi - r7[i];
      dy = dy > half ? dy - period : dy;
      dy = dy <= -half ? dy + period : dy;
      if constexpr (kCoupled) dy += qa - r6[i];
      out[i] = d0 * d0 + d1 * d1 + d2 * d2 + d3 * d3 + d4 * d4 + d5 * d5 + dy * dy;
    }
    (void)qa;
    (void)r6;
  }

  static Real sample_cost(const Projector& s, const Query& q, int i) noexcept {
    Real c = 0.0;
    for (int r = 0; r < 6; ++r) {
      const Real d = q.q[r] - row(s, r)[i];
      c += d * d;
    }
    Real dy = wrap_scaled(q.psi - row(s, 7)[i], kPi * s.yaw_scale_, 2.0 * kPi * s.yaw_scale_);
    dy += q.qa - row(s, 6)[i];
    return c + dy * dy;
  }

  static Real sample_tau(const Projector& s, int i) noexcept {
    if (!s.trajectory_.periodic() && i == s.table_size_ - 1) return s.trajectory_.duration();
    return i * s.spacing_;
  }

  static Real tie_tolerance(const Projector& s) noexcept {
    return std::max(s.options_.hysteresis, kTieFloor);
  }

  static void insert(Scan& r, Real cost, int index, Real& worst) noexcept {
    int pos = r.count < kMaxCandidates ? r.count++ : kMaxCandidates - 1;
    while (pos > 0 && r.cand[pos - 1].cost > cost) {
      r.cand[pos] = r.cand[pos - 1];
      --pos;
    }
    r.cand[pos] = Candidate{cost, index};
    worst = r.count < kMaxCandidates ? kInf : r.cand[kMaxCandidates - 1].cost;
  }

  // Min and max of a block, in SIMD lanes (the compiler will not reorder a min reduction).
  static void block_range(const Real* __restrict c, int n, Real& lo, Real& hi) noexcept {
    int k = 0;
#if defined(MANREG_TABLE_SSE2)
    __m128d l0 = _mm_set1_pd(kInf), l1 = l0, u0 = _mm_set1_pd(-kInf), u1 = u0;
    for (; k + 4 <= n; k += 4) {
      const __m128d a = _mm_loadu_pd(c + k), b = _mm_loadu_pd(c + k + 2);
      l0 = _mm_min_pd(l0, a);
      l1 = _mm_min_pd(l1, b);
      u0 = _mm_max_pd(u0, a);
      u1 = _mm_max_pd(u1, b);
    }
    alignas(16) Real l[2], u[2];
    _mm_store_pd(l, _mm_min_pd(l0, l1));
    _mm_store_pd(u, _mm_max_pd(u0, u1));
    lo = std::min(l[0], l[1]);
    hi = std::max(u[0], u[1]);
#else
    lo = kInf;
    hi = -kInf;
#endif
    for (; k < n; ++k) {
      lo = std::min(lo, c[k]);
      hi = std::max(hi, c[k]);
    }
  }

  // The costs of samples [begin, begin + n) into buf, and their range into r (max_cost,
  // min_cost, argmin: the first sample at the minimum). Returns the block's minimum.
  template <bool kCoupled>
  static Real block_into_scan(const Projector& s, const Query& q, int begin, int n, Real* buf,
                              Scan& r) noexcept {
    block_costs<kCoupled>(s, q, begin, n, buf);
    Real lo, hi;
    block_range(buf, n, lo, hi);
    r.max_cost = std::max(r.max_cost, hi);
    if (lo < r.min_cost) {
      r.min_cost = lo;
      int k = 0;
      while (!(buf[k] == lo)) ++k;
      r.argmin = begin + k;
    }
    return lo;
  }

  // One pass over the table: the best few local minima of the sampled cost, its range.
  template <bool kCoupled>
  static void scan(const Projector& s, const Query& q, Scan& r) noexcept;

  // The cutoff of the pruned scan: the best first-sample cost seen plus every margin
  // project_global applies (extra: its branch hysteresis).
  static Real prune_cutoff(const Projector& s, Real best, Real extra) noexcept {
    // The radii include the curve between samples, so no margin for the dip between them:
    // ties (which go to the hint) and the branch hysteresis, with a little spare.
    return std::max<Real>(best + extra, best * (1.0 + 8.0 * tie_tolerance(s))) *
           (1.0 + by_scalar(1e-9, 1e-4f));
  }

  // The scan with pruning, for a P without yaw coupling (projection_table.cpp).
  static void scan_pruned(const Projector& s, const Query& q, Real extra, Scan& r) noexcept;

  // The sample a block's or group's radius is measured from: the middle one of its samples
  // first .. first + count (the last is the next span's first; a periodic curve's sample N is
  // sample 0).
  static int anchor(const Projector& s, int first, int count) noexcept {
    const int N = s.table_size_;
    const int intervals = s.trajectory_.periodic() ? N : N - 1;
    const int end = std::max(std::min(first + count, intervals), first);
    const int a = first + std::min(count / 2, end - first);
    return a >= N ? a - N : a;
  }

  // The radii of the pruned scan's blocks and groups (every curve point of the span within
  // this whitened distance, yaw modulo a turn, of the span's anchor sample).
  static const std::vector<Real>& block_radii(const Projector& s) noexcept {
    return s.bound_block_radius_;
  }
  static const std::vector<Real>& group_radii(const Projector& s) noexcept {
    return s.bound_group_radius_;
  }
  static bool yaw_coupled(const Projector& s) noexcept { return s.yaw_coupled_; }
};

// The smallest eigenvalue of the symmetric a, by cyclic Jacobi rotations: Projector::check's
// error value in the compact build (MANREG_COMPACT_NUMBERS: Eigen's eigensolver is about 3 KB
// of the Cortex-M4F's flash); the host reports Eigen's.
Real min_eigenvalue(Mat7 a) noexcept;

}  // namespace projection
}  // namespace MANREG_ABI
}  // namespace manreg
