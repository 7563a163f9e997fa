// The projection operator pi(z) = argmin_tau ||z - z_d(tau)||_P^2.
//
// A table of whitened samples finds every basin of the cost (global mode); safeguarded
// Newton on g(tau) = d(cost)/dtau / 2 = 0 refines a basin to machine precision (both modes).
#include "manreg/projection.hpp"

#include <Eigen/Cholesky>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <sstream>
#include <stdexcept>
#include <string>

namespace manreg {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr int kAutoTableSize = 2000;
constexpr double kAutoWarmWindow = 0.05;  // s
constexpr int kMaxTableSize = 10'000'000;
// The bottleneck is O(M^2) over at most this many samples (construction only).
constexpr int kMaxFarSamples = 512;
constexpr int kBlock = 256;         // scan block, costs kept on the stack
constexpr int kMaxCandidates = 4;   // local minima of the table kept by the scan
constexpr int kPruneBlock = 16;     // samples per block of the pruned scan
constexpr int kPruneGroup = 16;     // blocks per group of the pruned scan
constexpr int kPolishIterations = 40;  // global mode is robustness first
// Relative cost differences below this are rounding, whatever the hysteresis option says.
constexpr double kTieFloor = 1e-12;
// A Hessian below this fraction of its terms is flat: no strict minimum.
constexpr double kFlatHessian = 1e-10;

std::string num(double x) {
  std::ostringstream s;
  s.precision(17);
  s << x;
  return s.str();
}

[[noreturn]] void fail_options(const std::string& what) {
  throw std::invalid_argument("ProjectorOptions: " + what);
}

struct Candidate {
  double cost;
  int index;
};

// Cyclic or plain distance between two times.
double tau_distance(double a, double b, double period, bool periodic) noexcept {
  double d = std::abs(a - b);
  if (periodic) {
    d = std::fmod(d, period);
    d = std::min(d, period - d);
  }
  return d;
}

}  // namespace

const char* to_string(ProjectionStatus status) noexcept {
  switch (status) {
    case ProjectionStatus::converged: return "converged";
    case ProjectionStatus::clamped_start: return "clamped_start";
    case ProjectionStatus::clamped_end: return "clamped_end";
    case ProjectionStatus::degenerate: return "degenerate";
    case ProjectionStatus::fell_back_to_global: return "fell_back_to_global";
    case ProjectionStatus::not_converged: return "not_converged";
    case ProjectionStatus::invalid_input: return "invalid_input";
  }
  return "unknown";
}

void ProjectorOptions::validate() const {
  if (table_size != 0 && (table_size < 8 || table_size > kMaxTableSize))
    fail_options("table_size must be 0 (auto) or in [8, " + std::to_string(kMaxTableSize) +
                 "], got " + std::to_string(table_size));
  if (max_iterations < 1 || max_iterations > 1000)
    fail_options("max_iterations must be in [1, 1000], got " + std::to_string(max_iterations));
  if (!(tau_tolerance > 0.0) || !std::isfinite(tau_tolerance))
    fail_options("tau_tolerance must be positive and finite, got " + num(tau_tolerance));
  if (!(gradient_tolerance >= 0.0) || !std::isfinite(gradient_tolerance))
    fail_options("gradient_tolerance must be >= 0 and finite, got " + num(gradient_tolerance));
  if (!(warm_window >= 0.0) || !std::isfinite(warm_window))
    fail_options("warm_window must be >= 0 (0 = auto) and finite, got " + num(warm_window));
  if (!(hysteresis >= 0.0 && hysteresis < 1.0))
    fail_options("hysteresis must be in [0, 1), got " + num(hysteresis));
  if (!(hysteresis_cost >= 0.0) || !std::isfinite(hysteresis_cost))
    fail_options("hysteresis_cost must be >= 0 and finite, got " + num(hysteresis_cost));
  if (!(degenerate_speed >= 0.0) || !std::isfinite(degenerate_speed))
    fail_options("degenerate_speed must be >= 0 and finite, got " + num(degenerate_speed));
}

// ------------------------------------------------------------------------------ helpers

struct Projector::Detail {
  // A query in the scan coordinates (see the table layout in the header).
  struct Query {
    double q[6];  // U [p; v]
    double qa;    // s b.[p; v]
    double psi;   // s wrap(psi)
  };

  // Cost and its tau-derivatives at one tau, straight from the trajectory.
  struct Point {
    double tau = 0.0;
    double cost = 0.0;
    double g = 0.0;       // d cost / d tau / 2 = -(e^T P z_d')
    double H = 0.0;       // d g / d tau = z_d'^T P z_d' - e^T P z_d''
    double speed2 = 0.0;  // ||z_d'||_P^2
    double curvature = 0.0;  // e^T P z_d''
    double ey = 0.0;         // wrap(e_psi)
    double cp = 0.0;         // s b.e_pv: the yaw coupling of the split cost (0 without)
  };

  struct Solve {
    Point p;
    int iterations = 0;
    int evaluations = 0;
    ProjectionStatus status = ProjectionStatus::converged;
  };

  struct Scan {
    Candidate cand[kMaxCandidates];
    int count = 0;
    double min_cost = kInf;
    double max_cost = -kInf;
    int argmin = 0;
    // The pruned scan's kept blocks, for the branch-and-bound; when
    // kept_all, it scans every block itself.
    static constexpr int kMaxKept = 48;
    bool kept_all = true;
    int kept_count = 0;
    int kept[kMaxKept];
    double kept_min[kMaxKept];  // the block's smallest sample cost
  };

  static Query prepare(const Projector& s, const Vec7& z) noexcept {
    Query out;
    const Eigen::Matrix<double, 6, 1> pv = z.head<6>();
    Eigen::Map<Eigen::Matrix<double, 6, 1>>(out.q) = s.scan_U_ * pv;
    out.qa = s.yaw_coupling_.dot(pv);
    out.psi = s.yaw_scale_ * wrap_angle(z(zi::psi));
    return out;
  }

  static const double* row(const Projector& s, int r) noexcept {
    return s.table_.data() + static_cast<std::size_t>(r) * s.table_stride_;
  }

  // Yaw difference of two scaled angles in (-pi s, pi s], wrapped to the same range.
  static inline double wrap_scaled(double d, double half, double period) noexcept {
    d = d > half ? d - period : d;
    d = d <= -half ? d + period : d;
    return d;
  }

  // Costs of samples [begin, begin + n): the vectorizable inner loop of the global scan.
  template <bool kCoupled>
  static void block_costs(const Projector& s, const Query& q, int begin, int n,
                          double* __restrict out) noexcept {
    const double* __restrict r0 = row(s, 0) + begin;
    const double* __restrict r1 = row(s, 1) + begin;
    const double* __restrict r2 = row(s, 2) + begin;
    const double* __restrict r3 = row(s, 3) + begin;
    const double* __restrict r4 = row(s, 4) + begin;
    const double* __restrict r5 = row(s, 5) + begin;
    const double* __restrict r6 = row(s, 6) + begin;
    const double* __restrict r7 = row(s, 7) + begin;
    const double q0 = q.q[0], q1 = q.q[1], q2 = q.q[2], q3 = q.q[3], q4 = q.q[4], q5 = q.q[5];
    const double qa = q.qa, psi = q.psi;
    const double half = kPi * s.yaw_scale_, period = 2.0 * kPi * s.yaw_scale_;
    int i = 0;
#if defined(__SSE2__) && !defined(__AVX2__)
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
      const double d0 = q0 - r0[i], d1 = q1 - r1[i], d2 = q2 - r2[i];
      const double d3 = q3 - r3[i], d4 = q4 - r4[i], d5 = q5 - r5[i];
      double dy = psi - r7[i];
      dy = dy > half ? dy - period : dy;
      dy = dy <= -half ? dy + period : dy;
      if constexpr (kCoupled) dy += qa - r6[i];
      out[i] = d0 * d0 + d1 * d1 + d2 * d2 + d3 * d3 + d4 * d4 + d5 * d5 + dy * dy;
    }
    (void)qa;
    (void)r6;
  }

  static double sample_cost(const Projector& s, const Query& q, int i) noexcept {
    double c = 0.0;
    for (int r = 0; r < 6; ++r) {
      const double d = q.q[r] - row(s, r)[i];
      c += d * d;
    }
    double dy = wrap_scaled(q.psi - row(s, 7)[i], kPi * s.yaw_scale_, 2.0 * kPi * s.yaw_scale_);
    dy += q.qa - row(s, 6)[i];
    return c + dy * dy;
  }

  static double sample_tau(const Projector& s, int i) noexcept {
    if (!s.trajectory_.periodic() && i == s.table_size_ - 1) return s.trajectory_.duration();
    return i * s.spacing_;
  }

  static void evaluate(const Projector& s, const Vec7& z, double tau, Point& p) noexcept {
    StateJet jet;
    s.trajectory_.evaluate_state(tau, jet);
    p.tau = tau;
    if (s.axis_blocks_) {
      // P couples only p_i with v_i: three 2 x 2 blocks and the yaw weight, in scalars.
      const double ey = wrap_angle(z(zi::psi) - jet.z(zi::psi));
      const double wy = s.block_yy_;
      double cost = wy * ey * ey, g = wy * ey * jet.dz(6), speed2 = wy * jet.dz(6) * jet.dz(6);
      double curvature = wy * ey * jet.ddz(6);
      for (int a = 0; a < 3; ++a) {
        const int v = a + 3;
        const double pp = s.block_pp_[a], pv = s.block_pv_[a], vv = s.block_vv_[a];
        const double ea = z(a) - jet.z(a), ev = z(v) - jet.z(v);
        const double da = jet.dz(a), dv = jet.dz(v);
        const double Pea = pp * ea + pv * ev, Pev = pv * ea + vv * ev;
        cost += Pea * ea + Pev * ev;
        g += Pea * da + Pev * dv;
        speed2 += (pp * da + pv * dv) * da + (pv * da + vv * dv) * dv;
        curvature += Pea * jet.ddz(a) + Pev * jet.ddz(v);
      }
      p.cost = std::max(cost, 0.0);
      p.ey = ey;
      p.cp = 0.0;
      p.g = -g;
      p.speed2 = std::max(speed2, 0.0);
      p.curvature = curvature;
    } else {
      Vec7 e = z - jet.z;
      e(zi::psi) = wrap_angle(e(zi::psi));
      const Vec7 Pe = s.P_ * e;
      p.cost = std::max(e.dot(Pe), 0.0);
      p.ey = e(zi::psi);
      p.cp = s.yaw_coupled_ ? s.yaw_coupling_.dot(e.head<6>()) : 0.0;
      p.g = -Pe.dot(jet.dz);
      p.speed2 = std::max(jet.dz.dot(s.P_ * jet.dz), 0.0);
      p.curvature = Pe.dot(jet.ddz);
    }
    p.H = p.speed2 - p.curvature;
  }

  // Safeguarded Newton on g = 0 inside [lo, hi] starting at tau. lo_end / hi_end: that edge is
  // an end of a finite maneuver, where the KKT conditions may clamp. Unevaluated edges are a
  // trust region: when Newton would leave it, step halfway toward the edge (or onto a curve
  // end); once g has changed sign, bisect the bracket.
  // extrapolate: accept a last Newton step when its predicted error, |dH/dtau| / (2 H) *
  // step^2 with dH/dtau from the last two points, is far below tau_tolerance; without knots
  // the cost and gradient then come from the Taylor model (equal to an evaluation to
  // rounding), with knots from an evaluation there.
  static Solve newton(const Projector& s, const Vec7& z, double tau, double lo, double hi,
                      bool lo_end, bool hi_end, int max_iterations,
                      bool extrapolate = false) noexcept {
    const ProjectorOptions& o = s.options_;
    Solve out;
    evaluate(s, z, tau, out.p);
    out.evaluations = 1;
    bool have_lo = false, have_hi = false;
    double last_tau = 0.0, last_H = 0.0;  // the point before out.p (evaluations >= 2)
    for (;;) {
      Point& p = out.p;
      // KKT at the ends: the cost increases into the interval.
      if (lo_end && p.tau <= lo && p.g >= 0.0) {
        out.status = ProjectionStatus::clamped_start;
        break;
      }
      if (hi_end && p.tau >= hi && p.g <= 0.0) {
        out.status = ProjectionStatus::clamped_end;
        break;
      }
      if (p.g > 0.0) {
        hi = p.tau;
        have_hi = true;
      } else if (p.g < 0.0) {
        lo = p.tau;
        have_lo = true;
      }
      // Converged when the Newton step is below the tolerance, or, where the cost is flat in
      // tau (the step says nothing), when the gradient is.
      const bool curved = p.H > kFlatHessian * (p.speed2 + std::abs(p.curvature));
      if ((curved && std::abs(p.g) <= o.tau_tolerance * p.H) ||
          (!curved && std::abs(p.g) <= o.gradient_tolerance * (1.0 + p.speed2))) {
        out.status = ProjectionStatus::converged;
        break;
      }
      if (out.iterations >= max_iterations) {
        out.status = ProjectionStatus::not_converged;
        break;
      }
      double next = p.tau - p.g / p.H;
      bool toward_open_edge = false, to_end = false;
      if (!(p.H > 0.0) || !(next > lo && next < hi)) {
        if (have_lo && have_hi) {
          next = 0.5 * (lo + hi);
        } else {
          const bool down = p.g > 0.0;  // the cost decreases toward smaller tau
          const double edge = down ? lo : hi;
          to_end = down ? lo_end : hi_end;  // a curve end is tried directly (KKT)
          next = to_end ? edge : 0.5 * (p.tau + edge);
          toward_open_edge = !to_end;
        }
      }
      if (std::abs(next - p.tau) <= o.tau_tolerance && !(to_end && next != p.tau)) {
        // Pressed against an edge that was never bracketed: the minimum may lie beyond it.
        out.status = toward_open_edge ? ProjectionStatus::not_converged
                                      : ProjectionStatus::converged;
        break;
      }
      if (extrapolate && out.evaluations >= 2 && !toward_open_edge && !to_end && p.H > 0.0 &&
          next > lo && next < hi && next == p.tau - p.g / p.H && last_tau != p.tau) {
        const double step = next - p.tau;
        // error = |dH| / (2 H) step^2 with dH = (H - last_H) / (tau - last_tau), compared
        // without dividing (two divisions off the dependent chain).
        const double span = std::abs(p.tau - last_tau);
        if (std::abs(step) <= 1e-4 &&
            std::abs(p.H - last_H) * step * step <= 2e-2 * o.tau_tolerance * p.H * span) {
          ++out.iterations;
          out.status = ProjectionStatus::converged;
          if (!s.knots_.empty()) {
            // The model does not see a jump between: the cost and gradient are evaluated.
            evaluate(s, z, next, out.p);
            ++out.evaluations;
            break;
          }
          // No knot: the Taylor model's cost and gradient equal an evaluation to rounding
          // (its error, |dH| step^3 / 3, is below 1e-2 tau_tolerance H step here).
          const double dH = (p.H - last_H) / (p.tau - last_tau);
          p.cost = std::max(p.cost + p.g * step, 0.0);  // cost + 2 g step + H step^2
          p.g = 0.5 * dH * step * step;
          p.H += dH * step;
          p.tau = next;
          break;
        }
      }
      last_tau = p.tau;
      last_H = p.H;
      ++out.iterations;
      evaluate(s, z, next, out.p);
      ++out.evaluations;
    }
    return out;
  }

  static ProjectionResult to_result(const Solve& r) noexcept {
    ProjectionResult out;
    out.tau = r.p.tau;
    out.cost = r.p.cost;
    out.gradient = r.p.g;
    out.iterations = r.iterations;
    out.evaluations = r.evaluations;
    out.status = r.status;
    return out;
  }

  static bool slow(const Projector& s, const Point& p) noexcept {
    const double d = s.options_.degenerate_speed;
    return p.speed2 < d * d;
  }

  static double tie_tolerance(const Projector& s) noexcept {
    return std::max(s.options_.hysteresis, kTieFloor);
  }

  static void insert(Scan& r, double cost, int index, double& worst) noexcept {
    int pos = r.count < kMaxCandidates ? r.count++ : kMaxCandidates - 1;
    while (pos > 0 && r.cand[pos - 1].cost > cost) {
      r.cand[pos] = r.cand[pos - 1];
      --pos;
    }
    r.cand[pos] = Candidate{cost, index};
    worst = r.count < kMaxCandidates ? kInf : r.cand[kMaxCandidates - 1].cost;
  }

  // Min and max of a block, in SIMD lanes (the compiler will not reorder a min reduction).
  static void block_range(const double* __restrict c, int n, double& lo, double& hi) noexcept {
    int k = 0;
#if defined(__SSE2__)
    __m128d l0 = _mm_set1_pd(kInf), l1 = l0, u0 = _mm_set1_pd(-kInf), u1 = u0;
    for (; k + 4 <= n; k += 4) {
      const __m128d a = _mm_loadu_pd(c + k), b = _mm_loadu_pd(c + k + 2);
      l0 = _mm_min_pd(l0, a);
      l1 = _mm_min_pd(l1, b);
      u0 = _mm_max_pd(u0, a);
      u1 = _mm_max_pd(u1, b);
    }
    alignas(16) double l[2], u[2];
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
  static double block_into_scan(const Projector& s, const Query& q, int begin, int n,
                                double* buf, Scan& r) noexcept {
    block_costs<kCoupled>(s, q, begin, n, buf);
    double lo, hi;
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
  // Per block a branch-free min/max first; the serial local-minimum pass runs only in blocks
  // whose minimum could enter the candidate list (below its worst entry).
  template <bool kCoupled>
  static void scan(const Projector& s, const Query& q, Scan& r) noexcept {
    const int N = s.table_size_;
    const bool periodic = s.trajectory_.periodic();
    double buf[kBlock];
    double prev1 = periodic ? sample_cost(s, q, N - 1) : kInf;  // c(-1)
    double prev2 = kInf;
    double first = kInf;
    double worst = kInf;
    for (int begin = 0; begin < N; begin += kBlock) {
      const int n = std::min(kBlock, N - begin);
      const double lo = block_into_scan<kCoupled>(s, q, begin, n, buf, r);
      if (begin == 0) first = buf[0];
      // prev1 (sample begin + k - 1) is a local minimum of the sampled cost.
      if (prev1 < worst && prev1 <= prev2 && prev1 < buf[0] && begin > 0)
        insert(r, prev1, begin - 1, worst);
      if (lo < worst && n >= 2) {
        // Sample begin: its left neighbour is the previous block's last.
        if (buf[0] < worst && buf[0] <= prev1 && buf[0] < buf[1]) insert(r, buf[0], begin, worst);
        int k = 1;
#if defined(__SSE2__)
        // Samples 1 .. n - 2: a SIMD mask of local minima, then only its set bits.
        for (; k + 2 <= n - 1; k += 2) {
          const __m128d c = _mm_loadu_pd(buf + k);
          const __m128d m = _mm_and_pd(_mm_cmple_pd(c, _mm_loadu_pd(buf + k - 1)),
                                       _mm_cmplt_pd(c, _mm_loadu_pd(buf + k + 1)));
          const int bits = _mm_movemask_pd(_mm_and_pd(m, _mm_cmplt_pd(c, _mm_set1_pd(worst))));
          if (bits == 0) continue;
          for (int j = 0; j < 2; ++j) {
            const double cj = buf[k + j];
            if ((bits >> j & 1) && cj < worst) insert(r, cj, begin + k + j, worst);
          }
        }
#endif
        for (; k < n - 1; ++k) {
          const double c = buf[k];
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
    const double after = periodic ? first : kInf;
    if (prev1 < worst && prev1 <= prev2 && prev1 < after) insert(r, prev1, N - 1, worst);
    if (r.count == 0) insert(r, r.min_cost, r.argmin, worst);  // a plateau
  }

  // The scan with pruning (P without yaw coupling: the whitened cost is then the squared
  // distance of a product metric, R^6 x a circle, so the triangle inequality holds). The
  // samples of block b (kPruneBlock of them) lie within bound_block_radius_[b] of its first
  // sample, those of group g (kPruneGroup blocks) within bound_group_radius_[g] of its
  // first, so each cost there is at least (sqrt(c_first) - radius)^2. A group or block is
  // skipped when that bound exceeds the cutoff: the best first-sample cost seen plus every
  // margin project_global applies (`extra`: its branch hysteresis), so none of its samples
  // could be polished, tie, be held or be the minimum. Skipped parts add their bound to
  // max_cost, which keeps the flatness test right.
  static double prune_cutoff(const Projector& s, double best, double extra) noexcept {
    // The radii include the curve between samples, so no margin for the dip between them:
    // ties (which go to the hint) and the branch hysteresis, with a little spare.
    return std::max(best + extra, best * (1.0 + 8.0 * tie_tolerance(s))) * (1.0 + 1e-9);
  }

  static void scan_pruned(const Projector& s, const Query& q, double extra, Scan& r) noexcept {
    const int N = s.table_size_;
    const bool periodic = s.trajectory_.periodic();
    r.kept_all = false;
    const int groups = static_cast<int>(s.bound_group_radius_.size());
    const int blocks = static_cast<int>(s.bound_block_radius_.size());
    constexpr int kGroupSamples = kPruneBlock * kPruneGroup;
    auto group_below = [&](int g) {
      return std::sqrt(sample_cost(s, q, g * kGroupSamples)) -
             s.bound_group_radius_[static_cast<std::size_t>(g)];
    };
    auto block_below = [&](int b) {
      return std::sqrt(sample_cost(s, q, b * kPruneBlock)) -
             s.bound_block_radius_[static_cast<std::size_t>(b)];
    };
    // An upper bound on the minimum: first samples of the groups, then of the blocks in
    // the groups that the first cutoff keeps.
    double best = kInf;
    for (int g = 0; g < groups; ++g) best = std::min(best, sample_cost(s, q, g * kGroupSamples));
    double cutoff = std::sqrt(prune_cutoff(s, best, extra));
    for (int g = 0; g < groups; ++g) {
      if (group_below(g) > cutoff) continue;
      for (int b = g * kPruneGroup; b < std::min((g + 1) * kPruneGroup, blocks); ++b)
        best = std::min(best, sample_cost(s, q, b * kPruneBlock));
    }
    cutoff = std::sqrt(prune_cutoff(s, best, extra));

    auto cost_at = [&](long i) {
      if (periodic) return sample_cost(s, q, static_cast<int>(((i % N) + N) % N));
      return i < 0 || i >= N ? kInf : sample_cost(s, q, static_cast<int>(i));
    };
    double buf[kPruneBlock];
    double worst = kInf;
    for (int g = 0; g < groups; ++g) {
      const double gb = group_below(g);
      if (gb > cutoff) {
        r.max_cost = std::max(r.max_cost, gb * gb);
        continue;
      }
      for (int b = g * kPruneGroup; b < std::min((g + 1) * kPruneGroup, blocks); ++b) {
        const double bb = block_below(b);
        if (bb > cutoff) {
          r.max_cost = std::max(r.max_cost, bb * bb);
          continue;
        }
        const int begin = b * kPruneBlock;
        const int n = std::min(kPruneBlock, N - begin);
        const double lo = block_into_scan<false>(s, q, begin, n, buf, r);
        if (r.kept_count < Scan::kMaxKept) {
          r.kept[r.kept_count] = b;
          r.kept_min[r.kept_count] = lo;
          ++r.kept_count;
        } else {
          r.kept_all = true;
        }
        if (!(lo < worst)) continue;
        for (int k = 0; k < n; ++k) {
          const double c = buf[k];
          if (!(c < worst)) continue;
          const double left = k > 0 ? buf[k - 1] : cost_at(static_cast<long>(begin) - 1);
          const double right = k + 1 < n ? buf[k + 1] : cost_at(static_cast<long>(begin) + n);
          if (c <= left && c < right) insert(r, c, begin + k, worst);
        }
      }
    }
    if (r.count == 0) insert(r, r.min_cost, r.argmin, worst);  // a plateau
  }

  // Both one-sided limits at each piece boundary inside [lo, hi]: keep the best point.
  // Periodic curves are evaluated in [0, T] (the one-ulp side of a knot would not survive
  // the modulo) and answered in unwrapped time.
  // descends (optional): set when a one-sided limit off the piece of `answer` (unwrapped
  // time) has its cost falling into its own piece: a jump can leave a lower minimum inside
  // that piece while its limit costs more than the answer.
  static void check_knots(const Projector& s, const Vec7& z, double lo, double hi,
                          Solve& out, double answer = 0.0, bool* descends = nullptr) noexcept {
    if (s.knots_.empty() || !(hi >= lo)) return;
    const double T = s.trajectory_.duration();
    const bool periodic = s.trajectory_.periodic();
    const double base = periodic ? T * std::floor(lo / T) : 0.0;
    constexpr int kMaxSides = 16;
    double side_at[kMaxSides], side_fall[kMaxSides];  // knot; g times the side's direction
    int side_dir[kMaxSides], sides = 0;
    double piece_lo = -kInf, piece_hi = kInf;  // the knots around the answer
    for (int turn = 0; turn < (periodic ? 2 : 1); ++turn) {
      const double shift = base + turn * T;
      auto k = std::lower_bound(s.knots_.begin(), s.knots_.end(), lo - shift);
      for (; k != s.knots_.end() && *k + shift <= hi; ++k) {
        for (int side = 0; side < 2; ++side) {
          if (side == 1 && *k == 0.0) continue;  // its left side is the one of T
          const double tau = side == 0 ? *k : std::nextafter(*k, -kInf);
          Point p;
          evaluate(s, z, tau, p);
          p.tau = tau + shift;
          ++out.evaluations;
          if (descends != nullptr) {
            const double at = *k + shift;
            if (side == 0 && at <= answer) piece_lo = std::max(piece_lo, at);
            if (side == 0 && at > answer) piece_hi = std::min(piece_hi, at);
            if (sides < kMaxSides) {
              side_at[sides] = at;
              side_dir[sides] = side == 0 ? 1 : -1;
              side_fall[sides] = p.g * side_dir[sides];
              ++sides;
            } else {
              *descends = true;
            }
          }
          if (p.cost < out.p.cost) {
            out.p = p;
            out.status = ProjectionStatus::converged;
          }
        }
      }
    }
    for (int i = 0; i < sides; ++i) {
      const bool own = side_dir[i] > 0 ? side_at[i] == piece_lo : side_at[i] == piece_hi;
      if (!own && side_fall[i] < 0.0) *descends = true;
    }
  }

  // Newton from table sample i inside its neighbours, which bracket a minimum.
  static Solve polish(const Projector& s, const Vec7& z, int i) noexcept {
    const double h = s.spacing_;
    const double tau = sample_tau(s, i);
    const int iterations = std::max(s.options_.max_iterations, kPolishIterations);
    if (s.trajectory_.periodic()) {
      Solve out = newton(s, z, tau, tau - h, tau + h, false, false, iterations);
      check_knots(s, z, tau - h, tau + h, out);
      return out;
    }
    const double T = s.trajectory_.duration();
    const bool lo_end = i == 0, hi_end = i == s.table_size_ - 1;
    const double lo = lo_end ? 0.0 : tau - h;
    const double hi = hi_end ? T : std::min(tau + h, T);
    Solve out = newton(s, z, tau, lo, hi, lo_end, hi_end, iterations);
    check_knots(s, z, lo, hi, out);
    // The KKT test at an end is local: where the cost is flat (a maneuver that starts or
    // ends at rest has g = 0 there whatever z is) the end interval can hold a lower interior
    // minimum, so search it from inside as well.
    if (lo_end || hi_end) {
      const double inside = 0.5 * (lo + hi);
      const Solve other = newton(s, z, inside, lo, hi, lo_end, hi_end, iterations);
      const int evaluations = out.evaluations + other.evaluations;
      if (other.p.cost < out.p.cost) out = other;
      out.evaluations = evaluations;
    }
    return out;
  }

  // tau into the domain: [0, T) for a periodic curve (then unwrapped near the hint), [0, T].
  static double place(const Projector& s, double tau, double hint, bool has_hint) noexcept {
    const double T = s.trajectory_.duration();
    if (!s.trajectory_.periodic()) return std::min(std::max(tau, 0.0), T);
    tau -= T * std::floor(tau / T);
    if (!(tau >= 0.0 && tau < T)) tau = 0.0;
    if (has_hint) tau += T * std::round((hint - tau) / T);
    return tau;
  }

  static double far_cost_at(const Projector& s, double tau) noexcept {
    const int M = static_cast<int>(s.far_cost_.size());
    if (M == 0) return kInf;
    const double T = s.trajectory_.duration();
    if (s.trajectory_.periodic()) tau -= T * std::floor(tau * s.inverse_duration_);
    long k = static_cast<long>(tau * s.inverse_far_spacing_ + 0.5);  // tau >= 0 here
    if (s.trajectory_.periodic()) {
      k %= M;
      if (k < 0) k += M;
    } else {
      k = std::min<long>(std::max<long>(k, 0), M - 1);
    }
    return s.far_cost_[static_cast<std::size_t>(k)];
  }

  // ---------------------------------------------------------------- branch-and-bound
  // A point of the curve as the bounds see it: cost = pv + (dy + cp)^2 with dy = s wrap(e_psi)
  // and cp = s b.e_pv, so that the cost on another 2 pi branch m of the yaw error is
  // pv + (dy + cp + m 2 pi s)^2.
  struct End {
    double tau, cost, dy, cp;
  };

  static End sample_end(const Projector& s, const Query& q, int i, double tau) noexcept {
    const int N = s.table_size_;
    if (i >= N) i -= N;  // periodic: sample N is sample 0 at tau = T
    double c = 0.0;
    for (int r = 0; r < 6; ++r) {
      const double d = q.q[r] - row(s, r)[i];
      c += d * d;
    }
    const double dy = wrap_scaled(q.psi - row(s, 7)[i], kPi * s.yaw_scale_, 2.0 * kPi * s.yaw_scale_);
    const double cp = q.qa - row(s, 6)[i];
    return End{tau, c + (dy + cp) * (dy + cp), dy, cp};
  }

  // The squared lattice distance (yaw modulo a turn of the whitened yaw axis): at most the
  // cost, and its square root obeys the triangle inequality.
  static double lattice_cost(const Projector& s, const End& e) noexcept {
    if (!s.yaw_coupled_) return e.cost;
    const double period = 2.0 * kPi * s.yaw_scale_;
    const double y = e.dy + e.cp;
    const double r = y - period * std::nearbyint(y / period);
    return e.cost - y * y + r * r;
  }

  // Lower bound of a smooth cost on an interval of width w from its end values: sqrt(cost) is
  // L-Lipschitz, and d^2 cost / dtau^2 <= 2 (L^2 + |e| A) with |e| <= (da + db + L w) / 2.
  static double smooth_bound(double ca, double cb, double w, double L, double A) noexcept {
    const double da = std::sqrt(ca), db = std::sqrt(cb);
    const double lip = std::max(0.0, 0.5 * (da + db - L * w));
    const double e = 0.5 * (da + db + L * w);
    const double quad = std::min(ca, cb) - 0.25 * (L * L + e * A) * w * w;
    return std::max(lip * lip, quad);
  }

  enum class Kink { none, possible, unresolved };

  // Can the yaw error reach +-pi (the wrap) inside [a, b]? Y bounds |d dy / dtau|.
  static Kink kink(const Projector& s, const End& a, const End& b, double Y) noexcept {
    const double half = kPi * s.yaw_scale_, reach = Y * (b.tau - a.tau);
    if (reach >= half) return Kink::unresolved;
    if (std::abs(a.dy) + reach >= half && std::abs(b.dy) + reach >= half) return Kink::possible;
    return Kink::none;
  }

  static double node_bound(const Projector& s, const End& a, const End& b, int k, Kink kk) noexcept {
    const double w = b.tau - a.tau;
    const double L = s.interval_speed_[static_cast<std::size_t>(k)];
    const double A = s.interval_accel_[static_cast<std::size_t>(k)];
    if (kk == Kink::none) return smooth_bound(a.cost, b.cost, w, L, A);
    if (kk == Kink::unresolved) return 0.0;
    // Each 2 pi branch of the yaw error is smooth; the wrapped cost is one of them at every
    // tau (b's yaw error continued from a's branch: it moves by less than pi here).
    const double half = kPi * s.yaw_scale_, period = 2.0 * half;
    const double pva = a.cost - (a.dy + a.cp) * (a.dy + a.cp);
    const double pvb = b.cost - (b.dy + b.cp) * (b.dy + b.cp);
    const double dyb = a.dy + wrap_scaled(b.dy - a.dy, half, period);
    double out = kInf;
    for (int m = -1; m <= 1; ++m) {
      const double ya = a.dy + a.cp + m * period, yb = dyb + b.cp + m * period;
      out = std::min(out, smooth_bound(std::max(pva, 0.0) + ya * ya, std::max(pvb, 0.0) + yb * yb, w, L, A));
    }
    return out;
  }

  // The cost is convex on [a, b] (no kink there): d^2 cost / dtau^2 / 2 >= v_min^2 - |e| A.
  static bool convex(const Projector& s, const End& a, const End& b, int k) noexcept {
    const double w = b.tau - a.tau;
    const double L = s.interval_speed_[static_cast<std::size_t>(k)];
    const double A = s.interval_accel_[static_cast<std::size_t>(k)];
    const double v = s.interval_min_speed_[static_cast<std::size_t>(k)];
    const double e = 0.5 * (std::sqrt(a.cost) + std::sqrt(b.cost) + L * w);
    return e * A < v * v * (1.0 - 1e-9);
  }

  struct Search {
    const Projector& s;
    const Vec7& z;
    Solve& best;
    int& evaluations;
    int used = 0;
    bool capped = false;
    double rel = 0.0, abs = 0.0, threshold = 0.0;
    // Table intervals done - 1 and done: Newton found a critical point in them and the cost
    // is convex on both, so it is their minimum (-1: none).
    int done = -1;

    // A point better by rounding alone (a bisection midpoint beside the polished critical
    // point, its tau up to sqrt(eps c / H) away) does not replace the best: kTieFloor <= rel,
    // so the threshold, and with it the certificate, is unchanged.
    void offer(const Point& p, ProjectionStatus status) noexcept {
      if (!(p.cost < best.p.cost - kTieFloor * best.p.cost)) return;
      best.p = p;
      best.status = status;
      threshold = best.p.cost - rel * best.p.cost - abs;
    }
    End eval(double tau) noexcept {
      Point p;
      evaluate(s, z, tau, p);
      ++evaluations;
      ++used;
      offer(p, ProjectionStatus::converged);
      return End{tau, p.cost, s.yaw_scale_ * p.ey, p.cp};
    }

    // Every point of the knot-free [a, b] (table interval k) that may beat the threshold.
    void node(const End& a0, const End& b0, int k) noexcept {
      struct Pair {
        End a, b;
      };
      Pair stack[96];
      int top = 0;
      stack[top++] = Pair{a0, b0};
      const double Y = s.interval_yaw_rate_[static_cast<std::size_t>(k)];
      while (top > 0) {
        const Pair n = stack[--top];
        const Kink kk = kink(s, n.a, n.b, Y);
        if (!(node_bound(s, n.a, n.b, k, kk) < threshold)) continue;
        if (used >= kProjectionEvaluationCap) {
          capped = true;
          return;
        }
        if (kk == Kink::none && convex(s, n.a, n.b, k)) {
          // One minimum here: Newton with both edges as clamps finds it.
          const Solve r = newton(s, z, 0.5 * (n.a.tau + n.b.tau), n.a.tau, n.b.tau, true, true,
                                 std::max(s.options_.max_iterations, kPolishIterations));
          evaluations += r.evaluations;
          used += r.evaluations;
          if (r.status != ProjectionStatus::not_converged) {
            offer(r.p, ProjectionStatus::converged);
            continue;
          }
        }
        const double mid = 0.5 * (n.a.tau + n.b.tau);
        if (!(mid > n.a.tau && mid < n.b.tau) || top + 2 > 96) continue;  // resolved to an ulp
        const End m = eval(mid);
        stack[top++] = Pair{m, n.b};
        stack[top++] = Pair{n.a, m};
      }
    }

    // Table interval k = [tau_k, tau_k+1], cut at floor and at the knots inside it.
    void interval(int k, const End& ea, const End& eb, double floor) noexcept {
      if (!(eb.tau > floor)) return;
      const double L = s.interval_speed_[static_cast<std::size_t>(k)];
      auto first = std::upper_bound(s.knots_.begin(), s.knots_.end(), ea.tau);
      auto last = first;
      double jump = 0.0;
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
      const double w = eb.tau - ea.tau;
      const double d = std::sqrt(std::min(lattice_cost(s, ea), lattice_cost(s, eb))) - L * w - jump;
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

    // The intervals of the blocks the pruned scan kept (its cutoff is above the threshold,
    // its radii the same), whose smallest sample is near enough: an interval is skipped when
    // min(ca, cb) >= (sqrt(threshold) + L h + jumps)^2 (the Lipschitz bound).
    void run_kept(const Query& q, const Scan& scan) noexcept {
      const int N = s.table_size_;
      const bool periodic = s.trajectory_.periodic();
      const int intervals = periodic ? N : N - 1;
      const double T = s.trajectory_.duration();
      auto tau_of = [&](int i) { return i >= N || (!periodic && i == N - 1) ? T : i * s.spacing_; };
      for (int j = 0; j < scan.kept_count && !capped; ++j) {
        if (!(threshold > 0.0)) return;
        const int b = scan.kept[j];
        const int b0 = b * kPruneBlock, b1 = std::min(b0 + kPruneBlock, intervals);
        // With m = min(ca, cb): skipped when m >= lip (the Lipschitz bound), or, where m is
        // below kinkless (then no yaw kink can be inside: |dy| <= sqrt(m)), when m >= quad
        // (the curvature bound, increasing in m: root of x^2 - B x - C = threshold).
        const double h = s.spacing_, sq = std::sqrt(threshold);
        const double L = s.bound_block_speed_[static_cast<std::size_t>(b)];
        const double A = s.bound_block_accel_[static_cast<std::size_t>(b)];
        const double Y = s.bound_block_yaw_rate_[static_cast<std::size_t>(b)];
        const double reach = sq + L * h + s.max_interval_jump_;
        const double lip = reach * reach;
        const double B = 0.25 * A * h * h, C = 0.25 * (L * L + L * h * A) * h * h;
        const double root = 0.5 * (B + std::sqrt(B * B + 4.0 * (C + threshold)));
        const double quad = s.max_interval_jump_ > 0.0 ? kInf : root * root * (1.0 + 1e-12);
        const double open = std::max(0.0, kPi * s.yaw_scale_ - Y * h);
        const double kinkless = open * open;
        auto near = [&](double m) { return m < lip && !(m < kinkless && m >= quad); };
        // Every interval's min(ca, cb) is at least the smallest sample of the block and the
        // next block's first (the last interval's right end).
        const double lowest = std::min(scan.kept_min[j], sample_cost(s, q, b1 >= N ? 0 : b1));
        if (!(lowest < lip) || (lowest >= quad && lip <= kinkless)) continue;
        double ca = sample_cost(s, q, b0);
        for (int k = b0; k < b1 && !capped; ++k) {
          const double cb = sample_cost(s, q, k + 1 >= N ? 0 : k + 1);
          const bool keep = near(std::min(ca, cb));
          ca = cb;
          if (!keep) continue;
          const End ea = sample_end(s, q, k, tau_of(k)), eb = sample_end(s, q, k + 1, tau_of(k + 1));
          if (k == done - 1 || k == done) continue;  // certified by the polish
          interval(k, ea, eb, -kInf);
        }
      }
    }

    // All table intervals, skipping the blocks and groups that the triangle inequality
    // puts above the threshold.
    void run(const Query& q, double floor) noexcept {
      const int N = s.table_size_;
      const bool periodic = s.trajectory_.periodic();
      const int intervals = periodic ? N : N - 1;
      const double T = s.trajectory_.duration();
      auto tau_of = [&](int i) { return i >= N || (!periodic && i == N - 1) ? T : i * s.spacing_; };
      auto below = [&](int i, double radius) {
        const double d = std::sqrt(lattice_cost(s, sample_end(s, q, i, tau_of(i)))) - radius;
        return d <= 0.0 || d * d < threshold;
      };
      constexpr int kGroupIntervals = kPruneBlock * kPruneGroup;
      const int groups = static_cast<int>(s.bound_group_radius_.size());
      for (int g = 0; g < groups && !capped; ++g) {
        if (!(threshold > 0.0)) return;
        const int g0 = g * kGroupIntervals;
        if (tau_of(std::min(g0 + kGroupIntervals, intervals)) <= floor) continue;
        if (!below(g0, s.bound_group_radius_[static_cast<std::size_t>(g)])) continue;
        for (int b = g * kPruneGroup; b < std::min((g + 1) * kPruneGroup,
                                                    static_cast<int>(s.bound_block_radius_.size())); ++b) {
          const int b0 = b * kPruneBlock, b1 = std::min(b0 + kPruneBlock, intervals);
          if (tau_of(b1) <= floor) continue;
          if (!below(b0, s.bound_block_radius_[static_cast<std::size_t>(b)])) continue;
          End ea = sample_end(s, q, b0, tau_of(b0));
          for (int k = b0; k < b1 && !capped; ++k) {
            const End eb = sample_end(s, q, k + 1, tau_of(k + 1));
            // Quick Lipschitz test before the full bound.
            const double L = s.interval_speed_[static_cast<std::size_t>(k)];
            const double lip = 0.5 * (std::sqrt(lattice_cost(s, ea)) + std::sqrt(lattice_cost(s, eb)) -
                                      L * (eb.tau - ea.tau)) -
                               s.max_interval_jump_;
            if (lip <= 0.0 || lip * lip < threshold) interval(k, ea, eb, floor);
            ea = eb;
          }
        }
      }
    }
  };

  // Branch-and-bound over the table intervals: afterwards no point of [floor, T] costs less
  // than best - (rel best + abs) unless the evaluation cap was hit (returns false).
  // polished: the table sample whose bracket [tau_i - h, tau_i + h] Newton searched to best
  // (a converged critical point), or -1.
  static bool certify(const Projector& s, const Vec7& z, const Query& q, const Scan& scan,
                      Solve& best, int& evaluations, double floor = -kInf,
                      int polished = -1) noexcept {
    Search search{s, z, best, evaluations};
    if (polished >= 1 && polished + 1 < s.table_size_ &&
        (s.knots_.empty() || std::upper_bound(s.knots_.begin(), s.knots_.end(), sample_tau(s, polished - 1)) ==
                                 std::upper_bound(s.knots_.begin(), s.knots_.end(), sample_tau(s, polished + 1)))) {
      bool ok = true;
      for (int k = polished - 1; k <= polished && ok; ++k) {
        const End ea = sample_end(s, q, k, sample_tau(s, k)), eb = sample_end(s, q, k + 1, sample_tau(s, k + 1));
        ok = convex(s, ea, eb, k) &&
             kink(s, ea, eb, s.interval_yaw_rate_[static_cast<std::size_t>(k)]) == Kink::none;
      }
      if (ok) search.done = polished;
    }
    search.rel = std::max(s.options_.hysteresis, kProjectionRelativeTolerance);
    search.abs = kProjectionAbsoluteTolerance * (1.0 + z.dot(s.P_ * z));
    search.threshold = best.p.cost - search.rel * best.p.cost - search.abs;
    if (!(search.abs < kInf)) return true;
    if (!scan.kept_all && !s.yaw_coupled_ && !(floor > 0.0))
      search.run_kept(q, scan);
    else
      search.run(q, floor);
    return !search.capped;
  }

  // The status of a point the branch-and-bound found: at an end of a finite maneuver its
  // clamp (floor: project_after's edge, which is not an end), inside it converged.
  static void end_status(const Projector& s, Solve& r, double floor) noexcept {
    if (r.status != ProjectionStatus::converged || s.trajectory_.periodic()) return;
    if (r.p.tau >= s.trajectory_.duration() && r.p.g <= 0.0) r.status = ProjectionStatus::clamped_end;
    else if (r.p.tau <= 0.0 && floor <= 0.0 && r.p.g >= 0.0) r.status = ProjectionStatus::clamped_start;
  }

  // Never a success on a value that is not finite (a finite z far out overflows the cost).
  static ProjectionResult checked(const Projector& s, const ProjectionResult& r, double fallback) noexcept {
    if (std::isfinite(r.tau) && std::isfinite(r.cost) && std::isfinite(r.gradient)) return r;
    ProjectionResult out = invalid(s, std::isfinite(r.tau) ? r.tau : fallback);
    out.evaluations = r.evaluations;
    return out;
  }

  static ProjectionResult invalid(const Projector& s, double tau) noexcept {
    ProjectionResult out;
    if (!std::isfinite(tau)) tau = 0.0;
    if (!s.trajectory_.periodic()) tau = std::min(std::max(tau, 0.0), s.trajectory_.duration());
    out.tau = tau;
    out.status = ProjectionStatus::invalid_input;
    return out;
  }
};

// ------------------------------------------------------------------------------ construction

Projector::Projector(Trajectory trajectory, const Mat7& P, const ProjectorOptions& options)
    : trajectory_(std::move(trajectory)), P_(P), options_(options) {
  options_.validate();
  if (!P.allFinite()) throw std::invalid_argument("Projector: P must be finite");
  const double scale = P.cwiseAbs().maxCoeff();
  const double asymmetry = (P - P.transpose()).cwiseAbs().maxCoeff();
  if (asymmetry > 1e-9 * scale)
    throw std::invalid_argument("Projector: P must be symmetric, max |P - P^T| = " +
                                num(asymmetry) + " (max |P| = " + num(scale) + ")");
  P_ = 0.5 * (P + P.transpose());
  const Eigen::LLT<Mat7> llt(P_);
  if (llt.info() == Eigen::Success) W_ = llt.matrixU();
  if (llt.info() != Eigen::Success || !(W_.diagonal().minCoeff() > 0.0))
    throw std::invalid_argument("Projector: P must be positive definite (Cholesky failed)");

  // Split off yaw so that its wrapped error enters one channel.
  const double p_yaw = P_(zi::psi, zi::psi);
  const Eigen::Matrix<double, 6, 1> cross = P_.block<6, 1>(0, zi::psi);
  const Eigen::Matrix<double, 6, 6> schur =
      P_.topLeftCorner<6, 6>() - cross * cross.transpose() / p_yaw;
  const Eigen::LLT<Eigen::Matrix<double, 6, 6>> llt6(schur);
  if (llt6.info() != Eigen::Success)
    throw std::invalid_argument("Projector: P must be positive definite (Schur complement)");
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

  const double T = trajectory_.duration();
  if (trajectory_.kind() == Trajectory::Kind::piecewise_polynomial) {
    // Only where the state jumps (by more than rounding): a kink alone is found by bisection.
    auto jumps = [&](double knot, double before) {
      Vec7 d = trajectory_.state(knot) - trajectory_.state(before);
      d(zi::psi) = wrap_angle(d(zi::psi));
      return (W_ * d).norm() > 1e-12 * (1.0 + (W_ * trajectory_.state(knot)).norm());
    };
    double b = 0.0;  // summed like the trajectory's own breaks
    const auto& durations = trajectory_.piece_durations();
    if (trajectory_.periodic() && jumps(0.0, std::nextafter(T, 0.0))) knots_.push_back(0.0);
    for (std::size_t i = 0; i + 1 < durations.size(); ++i) {
      b += durations[i];
      if (jumps(b, std::nextafter(b, 0.0))) knots_.push_back(b);
    }
    if (trajectory_.periodic() && !knots_.empty() && knots_.front() == 0.0) knots_.push_back(T);
  }
  if (!(T > 0.0) || !std::isfinite(T))
    throw std::invalid_argument("Projector: trajectory duration must be positive, got " + num(T));
  const bool periodic = trajectory_.periodic();
  const int N = options_.table_size > 0 ? options_.table_size : kAutoTableSize;
  table_size_ = N;
  spacing_ = periodic ? T / N : T / (N - 1);
  table_stride_ = (N + 7) / 8 * 8;
  table_.assign(static_cast<std::size_t>(8) * table_stride_, 0.0);
  // The scan's aligned loads need 16-byte rows (operator new's alignment on x86-64).
  if (reinterpret_cast<std::uintptr_t>(table_.data()) % 16 != 0)
    throw std::logic_error("Projector: table storage is not 16-byte aligned");
  // Auto: at least a few 100 Hz control periods, which is how far the answer moves.
  warm_window_ = options_.warm_window > 0.0 ? options_.warm_window
                                            : std::max(4.0 * spacing_, kAutoWarmWindow);
  if (periodic) warm_window_ = std::min(warm_window_, 0.5 * T);

  // A tangent in the table's (whitened) coordinates: an isometry of the P-metric.
  auto to_table = [&](const Vec7& d) {
    Vec7 out;
    const Eigen::Matrix<double, 6, 1> pv = d.head<6>();
    out.head<6>() = scan_U_ * pv;
    out(6) = yaw_scale_ * d(zi::psi) + yaw_coupling_.dot(pv);
    return out;
  };
  // Samples, their whitened tangents (for the turning angle) and the local radius.
  std::vector<Vec7> tangent(static_cast<std::size_t>(N));
  std::vector<double> yaw(static_cast<std::size_t>(N));  // unwrapped along the table
  double rho = kInf;
  double max_speed2 = 0.0, max_accel2 = 0.0;
  StateJet jet;
  for (int i = 0; i < N; ++i) {
    trajectory_.evaluate_state(Detail::sample_tau(*this, i), jet);
    const Eigen::Matrix<double, 6, 1> pv = jet.z.head<6>();
    const Eigen::Matrix<double, 6, 1> u = scan_U_ * pv;
    for (int r = 0; r < 6; ++r) table_[static_cast<std::size_t>(r) * table_stride_ + i] = u(r);
    table_[6 * static_cast<std::size_t>(table_stride_) + i] = yaw_coupling_.dot(pv);
    table_[7 * static_cast<std::size_t>(table_stride_) + i] =
        yaw_scale_ * wrap_angle(jet.z(zi::psi));
    yaw[static_cast<std::size_t>(i)] =
        i == 0 ? jet.z(zi::psi)
               : yaw[static_cast<std::size_t>(i - 1)] +
                     wrap_angle(jet.z(zi::psi) - yaw[static_cast<std::size_t>(i - 1)]);
    tangent[static_cast<std::size_t>(i)] = to_table(jet.dz);
    const Vec7 wa = to_table(jet.ddz);
    const double v2 = tangent[static_cast<std::size_t>(i)].squaredNorm();
    const double a2 = wa.squaredNorm();
    const double va = tangent[static_cast<std::size_t>(i)].dot(wa);
    max_speed2 = std::max(max_speed2, v2);
    max_accel2 = std::max(max_accel2, a2);
    // Radius of curvature ||c'||^3 / ||c' ^ c''|| of the whitened curve c = W z_d.
    const double wedge2 = v2 * a2 - va * va;
    if (std::sqrt(v2) > options_.degenerate_speed && v2 > 0.0 && wedge2 > 0.0)
      rho = std::min(rho, v2 * std::sqrt(v2) / std::sqrt(wedge2));
  }
  max_speed_ = std::sqrt(max_speed2);
  max_accel_ = std::sqrt(max_accel2);

  // Per table interval: bounds on ||z_d'||_P, ||z_d''||_P and s |psi_d'| across it, from
  // points at most T / 8000 apart (at least 5 per interval; 25 % spare on the acceleration,
  // and the speed between points moves by at most the acceleration times half their gap).
  {
    const int intervals = periodic ? N : N - 1;
    const int sub = 4 * std::max(1, static_cast<int>(std::ceil(spacing_ * kAutoTableSize / T - 1e-9)));
    const double step = spacing_ / sub;
    interval_speed_.assign(static_cast<std::size_t>(N), 0.0);
    interval_accel_.assign(static_cast<std::size_t>(N), 0.0);
    interval_min_speed_.assign(static_cast<std::size_t>(N), 0.0);
    interval_yaw_rate_.assign(static_cast<std::size_t>(N), 0.0);
    for (int k = 0; k < intervals; ++k) {
      double v = 0.0, a = 0.0, v_min = kInf, y = 0.0, y_accel = 0.0;
      const double t0 = Detail::sample_tau(*this, k);
      for (int j = 0; j <= sub; ++j) {
        trajectory_.evaluate_state(std::min(t0 + j * step, periodic ? kInf : T), jet);
        const double speed = to_table(jet.dz).norm();
        v = std::max(v, speed);
        v_min = std::min(v_min, speed);
        a = std::max(a, to_table(jet.ddz).norm());
        y = std::max(y, yaw_scale_ * std::abs(jet.dz(zi::psi)));
        y_accel = std::max(y_accel, yaw_scale_ * std::abs(jet.ddz(zi::psi)));
      }
      a *= 1.25;
      interval_accel_[static_cast<std::size_t>(k)] = a;
      interval_speed_[static_cast<std::size_t>(k)] = v + 0.5 * a * step;
      interval_min_speed_[static_cast<std::size_t>(k)] = std::max(v_min - 0.5 * a * step, 0.0);
      interval_yaw_rate_[static_cast<std::size_t>(k)] = y + 0.5 * 1.25 * y_accel * step;
      max_yaw_rate_ = std::max(max_yaw_rate_, interval_yaw_rate_[static_cast<std::size_t>(k)] / yaw_scale_);
    }
  }

  // Knot jumps and the branch-and-bound block radii, in the lattice distance (yaw modulo a
  // turn of the whitened yaw axis).
  {
    const double period = 2.0 * kPi * yaw_scale_;
    auto lattice = [&](const Vec7& x, const Vec7& y) {
      Vec7 d = to_table(x) - to_table(y);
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
      const double k = knots_[i];
      const double left = k > 0.0 ? std::nextafter(k, -kInf) : std::nextafter(T, -kInf);
      knot_jump_[i] = lattice(trajectory_.state(k), trajectory_.state(left)) * (1.0 + 1e-9);
    }
    const int intervals = periodic ? N : N - 1;
    std::vector<double> jump_in(static_cast<std::size_t>(intervals), 0.0);  // summed over (a, b]
    for (std::size_t i = 0; i < knots_.size(); ++i) {
      int k = static_cast<int>(std::ceil(knots_[i] / spacing_)) - 1;
      k = std::min(std::max(k, 0), intervals - 1);
      // A knot on a sample belongs to the interval that ends there.
      while (k > 0 && Detail::sample_tau(*this, k) >= knots_[i]) --k;
      while (k + 1 < intervals && Detail::sample_tau(*this, k + 1) < knots_[i]) ++k;
      if (knots_[i] > 0.0) jump_in[static_cast<std::size_t>(k)] += knot_jump_[i];
    }
    max_interval_jump_ = 0.0;
    for (double j : jump_in) max_interval_jump_ = std::max(max_interval_jump_, j);
    auto radius = [&](int first, int count) {
      const int end = std::max(std::min(first + count, intervals), first);
      const Vec7 c0 = table_point(first);
      double r = 0.0, L = 0.0, J = 0.0;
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
      return (r + 0.5 * L * spacing_ + J) * (1.0 + 1e-12) + 1e-300;
    };
    // Counted in samples (the pruned scan's blocks): a last block may hold no interval.
    const int blocks = (N + kPruneBlock - 1) / kPruneBlock;
    const int groups = (N + kPruneBlock * kPruneGroup - 1) / (kPruneBlock * kPruneGroup);
    bound_block_radius_.resize(static_cast<std::size_t>(blocks));
    bound_block_speed_.assign(static_cast<std::size_t>(blocks), 0.0);
    bound_block_accel_.assign(static_cast<std::size_t>(blocks), 0.0);
    bound_block_yaw_rate_.assign(static_cast<std::size_t>(blocks), 0.0);
    for (int k = 0; k < intervals; ++k) {
      const std::size_t b = static_cast<std::size_t>(k / kPruneBlock), kk = static_cast<std::size_t>(k);
      bound_block_speed_[b] = std::max(bound_block_speed_[b], interval_speed_[kk]);
      bound_block_accel_[b] = std::max(bound_block_accel_[b], interval_accel_[kk]);
      bound_block_yaw_rate_[b] = std::max(bound_block_yaw_rate_[b], interval_yaw_rate_[kk]);
    }
    bound_group_radius_.resize(static_cast<std::size_t>(groups));
    for (int b = 0; b < blocks; ++b)
      bound_block_radius_[static_cast<std::size_t>(b)] = radius(b * kPruneBlock, kPruneBlock);
    for (int g = 0; g < groups; ++g)
      bound_group_radius_[static_cast<std::size_t>(g)] =
          radius(g * kPruneBlock * kPruneGroup, kPruneBlock * kPruneGroup);
  }

  // Cumulative turning of the whitened tangent (stationary samples carry no direction).
  std::vector<double> turning(static_cast<std::size_t>(N), 0.0);
  const double still = std::max(options_.degenerate_speed, 1e-12 * max_speed_);
  auto angle = [](const Vec7& a, const Vec7& b) {
    const double c = a.dot(b);
    const double s2 = std::max(a.squaredNorm() * b.squaredNorm() - c * c, 0.0);
    return std::atan2(std::sqrt(s2), c);
  };
  int last = -1;
  for (int i = 0; i < N; ++i) {
    const Vec7& t = tangent[static_cast<std::size_t>(i)];
    double add = 0.0;
    if (t.norm() > still) {
      if (last >= 0) add = angle(tangent[static_cast<std::size_t>(last)], t);
      last = i;
    }
    turning[static_cast<std::size_t>(i)] = (i > 0 ? turning[static_cast<std::size_t>(i - 1)] : 0.0) + add;
  }
  double total_turning = turning.back();
  if (periodic && last >= 0) {
    int first_moving = 0;
    while (tangent[static_cast<std::size_t>(first_moving)].norm() <= still) ++first_moving;
    total_turning += angle(tangent[static_cast<std::size_t>(last)],
                           tangent[static_cast<std::size_t>(first_moving)]);
  }

  // On a grid of at most kMaxFarSamples (O(M^2), construction only):
  //  - the local tube: for each grid sample m, a radius r_m such that a state within r_m of
  //    c(tau_m) has no second minimizer. A competitor sigma of the answer tau costs at most
  //    r^2, so |D| <= 2 r for the chord D = c(sigma) - c(tau) (taken the way round the yaw
  //    circle that the state's yaw error takes). If sigma is a critical point like tau, the
  //    state also lies on both normal hyperplanes, so r >= |D.u_sigma| / sin(u_tau, u_sigma)
  //    (u the unit tangents; this is the radius for a circle, and tends to the radius of
  //    curvature for close samples). Ends of a finite maneuver (KKT points) and points at
  //    rest compete from |D| / 2 alone. The yaw error wraps: the cost is not smooth across
  //    the yaw cut, so the two nearest turns of the yaw circle both count.
  //  - the reported bottleneck: the smallest distance to parts of the curve reached only with
  //    the tangent turning by more than pi/2, the yaw by more than pi, or another turn of the
  //    yaw circle than along the curve.
  const int stride = (N + kMaxFarSamples - 1) / kMaxFarSamples;
  const int M = periodic ? N / stride : (N - 1) / stride + 1;
  far_spacing_ = stride * spacing_;
  inverse_far_spacing_ = 1.0 / far_spacing_;
  inverse_duration_ = 1.0 / T;
  std::vector<double> coarse(static_cast<std::size_t>(8) * M);
  std::vector<double> cum(static_cast<std::size_t>(M)), cum_yaw(static_cast<std::size_t>(M));
  std::vector<Vec7> unit(static_cast<std::size_t>(M));  // zero where at rest
  std::vector<char> free_point(static_cast<std::size_t>(M));  // competes without being critical
  for (int m = 0; m < M; ++m) {
    const std::size_t i = static_cast<std::size_t>(m) * stride;
    for (int r = 0; r < 8; ++r)
      coarse[static_cast<std::size_t>(r) * M + m] = table_[static_cast<std::size_t>(r) * table_stride_ + i];
    cum[static_cast<std::size_t>(m)] = turning[i];
    cum_yaw[static_cast<std::size_t>(m)] = yaw[i];
    const double speed = tangent[i].norm();
    unit[static_cast<std::size_t>(m)] = speed > still ? Vec7(tangent[i] / speed) : Vec7::Zero();
    free_point[static_cast<std::size_t>(m)] =
        (!periodic && (m == 0 || m == M - 1)) || !(speed > still);
  }
  const double period_yaw =
      yaw.back() + wrap_angle(yaw.front() - yaw.back()) - yaw.front();  // periodic only
  // Squared distances until the end.
  std::vector<double> bottleneck2(static_cast<std::size_t>(M), kInf);
  std::vector<double> local(static_cast<std::size_t>(M), kInf);  // local tube radius
  // Curve points lie within half a grid step of a grid sample (up to a whole step beyond
  // the last one of a finite maneuver when the grid is coarser than the table), so within
  // cell_slack = (the speed bound there) x that step: local speeds, so that the tube is not
  // shrunk to nothing near where the maneuver is at rest.
  std::vector<double> cell_slack(static_cast<std::size_t>(M));
  {
    const int reach = (stride + 1) / 2;
    const int intervals = periodic ? N : N - 1;
    for (int m = 0; m < M; ++m) {
      const int i = m * stride;
      const bool last = !periodic && m == M - 1 && stride > 1;
      double v = 0.0;
      for (int k = i - (last ? stride : reach); k < i + (last ? stride : reach); ++k) {
        const int kk = periodic ? ((k % N) + N) % N : std::min(std::max(k, 0), intervals - 1);
        v = std::max(v, interval_speed_[static_cast<std::size_t>(kk)]);
      }
      cell_slack[static_cast<std::size_t>(m)] = v * far_spacing_ * (last ? 1.0 : 0.5);
    }
  }
  const double quarter = 0.5 * kPi;
  const double lap = 2.0 * kPi * yaw_scale_;
  const long period_turns = periodic ? std::lround(period_yaw / (2.0 * kPi)) : 0;
  for (int m = 0; m < M; ++m) {
    const double base = cum[static_cast<std::size_t>(m)];
    const double base_yaw = cum_yaw[static_cast<std::size_t>(m)];
    const double* c[8];
    double a[8];
    for (int r = 0; r < 8; ++r) {
      c[r] = coarse.data() + static_cast<std::size_t>(r) * M;
      a[r] = c[r][m];
    }
    double best_far = bottleneck2[static_cast<std::size_t>(m)];
    for (int j = m + 1; j < M; ++j) {
      double d2 = 0.0;
      for (int r = 0; r < 6; ++r) {
        const double d = c[r][j] - a[r];
        d2 += d * d;
      }
      // Whitened yaw difference along the forward path; its nearest turn k0 of the yaw circle.
      const double dyaw = cum_yaw[static_cast<std::size_t>(j)] - base_yaw;
      const double y = yaw_scale_ * dyaw + (c[6][j] - a[6]);
      const double x = y / lap;
      const long k0 = static_cast<long>(x + (x >= 0.0 ? 0.5 : -0.5));
      const double rest = y - static_cast<double>(k0) * lap;  // |rest| <= lap / 2
      const long k1 = k0 + (rest > 0.0 ? 1 : -1);             // the next nearest turn

      const double turn = cum[static_cast<std::size_t>(j)] - base;
      const bool near_forward = turn <= quarter && std::abs(dyaw) <= kPi;
      const bool near_backward = periodic && total_turning - turn <= quarter &&
                                 std::abs(dyaw - period_yaw) <= kPi;
      auto taken = [&](long k) {
        return (near_forward && k == 0) || (near_backward && k == period_turns);
      };
      if (!taken(k0) || !taken(k1)) {
        const double dy = !taken(k0) ? std::abs(rest) : lap - std::abs(rest);
        const double far2 = d2 + dy * dy;
        best_far = std::min(best_far, far2);
        bottleneck2[static_cast<std::size_t>(j)] = std::min(bottleneck2[static_cast<std::size_t>(j)], far2);
      }
    }
    bottleneck2[static_cast<std::size_t>(m)] = best_far;
  }

  // Local tube: every other sample j (in order along the curve, so that the sign of
  // f = D.u_j can be followed: where it changes between two samples the hyperplanes meet
  // arbitrarily close to c_m, and only |D| / 2 is left), for the two nearest turns of the
  // yaw circle.
  for (int m = 0; m < M; ++m) {
    const double base_yaw = cum_yaw[static_cast<std::size_t>(m)];
    const Vec7& um = unit[static_cast<std::size_t>(m)];
    const bool m_free = free_point[static_cast<std::size_t>(m)] != 0;
    const double* c[8];
    double a[8];
    for (int r = 0; r < 8; ++r) {
      c[r] = coarse.data() + static_cast<std::size_t>(r) * M;
      a[r] = c[r][m];
    }
    double best = kInf;  // a distance: min over competitors j of sqrt(bound) - slack
    long prev_k[2] = {0, 0};
    double prev_f[2] = {0.0, 0.0}, prev_q[2] = {0.0, 0.0};
    bool have_prev = false;
    int prev_j = m;
    for (int step = 1; step < M; ++step) {
      int j = m + step;
      double dyaw;
      if (periodic) {
        const bool wrapped = j >= M;
        if (wrapped) j -= M;
        dyaw = cum_yaw[static_cast<std::size_t>(j)] - base_yaw + (wrapped ? period_yaw : 0.0);
      } else {
        if (j >= M) j -= M;  // then 0 .. m - 1: not contiguous with the part after m
        if (j == 0) have_prev = false;
        dyaw = cum_yaw[static_cast<std::size_t>(j)] - base_yaw;
      }
      const Vec7& uj = unit[static_cast<std::size_t>(j)];
      const bool j_free = free_point[static_cast<std::size_t>(j)] != 0;
      double d2 = 0.0, cj = 0.0;
      for (int r = 0; r < 6; ++r) {
        const double d = c[r][j] - a[r];
        d2 += d * d;
        cj += d * uj(r);
      }
      const double y = yaw_scale_ * dyaw + (c[6][j] - a[6]);
      const double x = y / lap;
      const long k0 = static_cast<long>(x + (x >= 0.0 ? 0.5 : -0.5));
      const long ks[2] = {k0, k0 + (y - static_cast<double>(k0) * lap > 0.0 ? 1 : -1)};
      const double cos_mj = um.dot(uj);
      const double denom = m_free ? 1.0 : std::max(1.0 - cos_mj * cos_mj, 1e-300);
      double f[2], q[2];
      for (int n = 0; n < 2; ++n) {
        const double yk = y - static_cast<double>(ks[n]) * lap;
        q[n] = 0.25 * (d2 + yk * yk);
        f[n] = cj + yk * uj(6);
        double bound = j_free ? q[n] : std::max(q[n], f[n] * f[n] / denom);
        double slack_j = cell_slack[static_cast<std::size_t>(j)];
        if (have_prev && !j_free)
          for (int o = 0; o < 2; ++o)
            if (prev_k[o] == ks[n] && prev_f[o] * f[n] <= 0.0) {
              bound = std::min(q[n], prev_q[o]);
              slack_j = std::max(slack_j, cell_slack[static_cast<std::size_t>(prev_j)]);
            }
        best = std::min(best, std::sqrt(bound) - slack_j);
      }
      for (int n = 0; n < 2; ++n) {
        prev_k[n] = ks[n];
        prev_f[n] = j_free ? 0.0 : f[n];  // a free point restarts the sign
        prev_q[n] = q[n];
      }
      have_prev = !j_free;
      prev_j = j;
    }
    local[static_cast<std::size_t>(m)] = best - cell_slack[static_cast<std::size_t>(m)];
  }
  // Curve points lie within max_speed * grid / 2 of a grid sample (up to a whole grid step
  // before the end of a finite maneuver when the grid is coarser than the table).
  const double slack = (!periodic && stride > 1 ? 1.5 : 1.0) * far_spacing_ * max_speed_;
  far_cost_.assign(static_cast<std::size_t>(M), kInf);
  double min_bottleneck = kInf;
  for (int m = 0; m < M; ++m) {
    const double b = std::sqrt(bottleneck2[static_cast<std::size_t>(m)]);
    if (std::isfinite(b)) min_bottleneck = std::min(min_bottleneck, std::max(b - slack, 0.0));
    const double r = std::max(local[static_cast<std::size_t>(m)], 0.0);
    far_cost_[static_cast<std::size_t>(m)] = std::isfinite(r) ? r * r : kInf;
  }
  tube_.rho_local = rho;
  tube_.bottleneck = min_bottleneck;
  const double radius = std::min(rho, 0.5 * min_bottleneck);
  tube_.c_star = radius * radius;
}

UniquenessTube Projector::uniqueness_tube() const { return tube_; }

// ------------------------------------------------------------------------------ queries

double Projector::cost(const Vec7& z, double tau) const noexcept {
  if (!z.allFinite() || !std::isfinite(tau)) return kInf;
  Detail::Point p;
  Detail::evaluate(*this, z, tau, p);
  return p.cost;
}

ProjectionResult Projector::project_global(const Vec7& z, double tau_hint) const noexcept {
  const bool has_hint = std::isfinite(tau_hint);
  if (!z.allFinite()) return Detail::invalid(*this, has_hint ? tau_hint : 0.0);
  const bool periodic = trajectory_.periodic();
  const double T = trajectory_.duration();

  const Detail::Query q = Detail::prepare(*this, z);
  Detail::Scan scan;
  if (yaw_coupled_)
    Detail::scan<true>(*this, q, scan);
  else
    Detail::scan_pruned(*this, q, has_hint ? options_.hysteresis_cost : 0.0, scan);

  const double tie = Detail::tie_tolerance(*this);
  // Flat over the whole table: every tau is as close as any other (circle centre at rest).
  if (scan.max_cost - scan.min_cost <= tie * scan.max_cost) {
    const double tau = has_hint ? Detail::place(*this, tau_hint, tau_hint, true)
                                : Detail::sample_tau(*this, scan.argmin);
    Detail::Solve s;
    Detail::evaluate(*this, z, tau, s.p);
    s.evaluations = 1;
    s.status = ProjectionStatus::degenerate;
    return Detail::to_result(s);
  }

  // Polish the best two basins, and any other that sampling error (or, with a hint, the
  // branch hysteresis) could make the chosen one.
  const double held = has_hint ? options_.hysteresis_cost : 0.0;
  Detail::Solve solved[kMaxCandidates + 1];
  int bracket[kMaxCandidates + 1];  // the table sample each was polished from (-1: none)
  int count = 0, evaluations = 0;
  const double h = spacing_;
  for (int k = 0; k < scan.count; ++k) {
    const double c = scan.cand[k].cost;
    const double margin =
        0.5 * (max_speed_ * max_speed_ + (std::sqrt(c) + max_speed_ * h) * max_accel_) * h * h;
    if (k >= 2 && c - margin > scan.cand[0].cost + held) continue;
    solved[count] = Detail::polish(*this, z, scan.cand[k].index);
    bracket[count] = scan.cand[k].index;
    evaluations += solved[count].evaluations;
    ++count;
  }
  // The branch hysteresis compares the best with the hint's own branch, which the scan's
  // few candidates can miss where the cost is flat (a maneuver at rest at one point twice,
  // before and after a figure: every sample of both rests costs the same up to rounding).
  if (held > 0.0) {
    const int N = table_size_;
    auto at = [&](int j) { return periodic ? ((j % N) + N) % N : j; };
    // Near a scan candidate: polished already, or too costly to be held.
    auto covered = [&](int j) {
      for (int k = 0; k < scan.count; ++k) {
        const int d = std::abs(scan.cand[k].index - j);
        if (d <= 1 || (periodic && d >= N - 1)) return true;
      }
      return false;
    };
    const double local = Detail::place(*this, tau_hint, tau_hint, true);
    const double wrapped = periodic ? local - T * std::floor(local / T) : local;
    int i = at(std::min(std::max(static_cast<int>(std::lround(wrapped / h)), 0), N - (periodic ? 0 : 1)));
    // Down the sampled cost from the hint to its basin's sampled minimum, then polish.
    bool skip = covered(i);
    double c = Detail::sample_cost(*this, q, i);
    for (int step = 0; !skip && step < N; ++step) {
      const double cl = (periodic || i >= 1) ? Detail::sample_cost(*this, q, at(i - 1)) : kInf;
      const double cr = (periodic || i + 1 < N) ? Detail::sample_cost(*this, q, at(i + 1)) : kInf;
      if (!(cl < c) && !(cr < c)) break;
      i = cl < cr ? at(i - 1) : at(i + 1);
      c = std::min(cl, cr);
      skip = covered(i);
    }
    if (!skip) {
      const Detail::Solve r = Detail::polish(*this, z, i);
      evaluations += r.evaluations;
      if (r.status != ProjectionStatus::not_converged) {
        bracket[count] = -1;
        solved[count++] = r;
      }
    }
  }
  int best = 0;
  for (int k = 1; k < count; ++k)
    if (solved[k].p.cost < solved[best].p.cost) best = k;
  // The best one's polish bracket, when its Newton converged to a critical point there.
  const bool critical = bracket[best] >= 0 && solved[best].status == ProjectionStatus::converged &&
                        solved[best].p.H > 0.0;
  const bool certified = Detail::certify(*this, z, q, scan, solved[best], evaluations, -kInf,
                                         critical ? bracket[best] : -1);
  Detail::end_status(*this, solved[best], -kInf);

  // Near ties: another minimum as close within the hysteresis. Distinct minima make pi a
  // set (degenerate); with a hint the tie goes to the one nearest to it.
  // Costs closer than a 1e-9 relative distance are one cost (e.g. a curve's coinciding ends).
  double q2 = q.qa * q.qa + q.psi * q.psi;
  for (double x : q.q) q2 += x * x;
  const double floor = 1e-18 * (1.0 + q2);
  const double best_cost = solved[best].p.cost;
  bool degenerate = false;
  int chosen = best;
  double chosen_distance = has_hint ? tau_distance(solved[best].p.tau, tau_hint, T, periodic) : 0.0;
  // Branch hysteresis (hysteresis_cost): with a hint, a minimum within it of the best is
  // held if it lies nearer the hint; not a degenerate answer, a choice of branch.
  for (int k = 0; k < count; ++k) {
    if (k == best) continue;
    const bool tied = solved[k].p.cost <= best_cost + tie * best_cost + floor;
    if (!tied && solved[k].p.cost > best_cost + held) continue;
    if (tied && tau_distance(solved[k].p.tau, solved[best].p.tau, T, periodic) > 2.0 * h)
      degenerate = true;
    if (has_hint) {
      const double d = tau_distance(solved[k].p.tau, tau_hint, T, periodic);
      if (d < chosen_distance) {
        chosen = k;
        chosen_distance = d;
      }
    }
  }

  ProjectionResult out = Detail::to_result(solved[chosen]);
  out.evaluations = evaluations;
  out.tau = Detail::place(*this, out.tau, tau_hint, has_hint);
  if (degenerate || Detail::slow(*this, solved[chosen].p)) out.status = ProjectionStatus::degenerate;
  if (!certified) out.status = ProjectionStatus::not_converged;
  return Detail::checked(*this, out, has_hint ? tau_hint : 0.0);
}

ProjectionResult Projector::project_after(const Vec7& z, double tau_min) const noexcept {
  if (!z.allFinite() || std::isnan(tau_min)) return Detail::invalid(*this, tau_min);
  const double T = trajectory_.duration();
  if (trajectory_.periodic() || !(tau_min > 0.0)) return project_global(z);
  tau_min = std::min(tau_min, T);

  // The local minima of the sampled cost after tau_min, its edge included, each polished
  // inside its two intervals cut at tau_min (an upper bound); then the branch-and-bound
  // over [tau_min, T] (as in project_global).
  const Detail::Query q = Detail::prepare(*this, z);
  const int N = table_size_;
  const double h = spacing_;
  const int iterations = std::max(options_.max_iterations, kPolishIterations);
  int first = static_cast<int>(std::ceil(tau_min / h));
  first = std::min(std::max(first, 0), N - 1);
  Detail::Scan scan;
  double worst = kInf, prev2 = kInf, prev1 = kInf;  // costs of samples i - 2, i - 1
  double buf[kBlock];
  for (int begin = first & ~1; begin < N; begin += kBlock) {  // even: aligned loads
    const int n = std::min(kBlock, N - begin);
    Detail::block_costs<true>(*this, q, begin, n, buf);
    for (int k = 0; k < n; ++k) {
      // Sample i - 1 is a local minimum (the first sample's left neighbour is the edge).
      const int i = begin + k;
      if (i < first) continue;
      if (i - 1 >= first && prev1 < worst && prev1 <= prev2 && prev1 < buf[k])
        Detail::insert(scan, prev1, i - 1, worst);
      prev2 = prev1;
      prev1 = buf[k];
    }
  }
  if (prev1 < worst && prev1 <= prev2) Detail::insert(scan, prev1, N - 1, worst);

  int evaluations = 0;
  const auto polish_in = [&](double tau, double lo, double hi) {
    const bool hi_end = hi >= T;
    Detail::Solve r = Detail::newton(*this, z, tau, lo, hi, true, hi_end, iterations);
    if (r.status == ProjectionStatus::clamped_start) r.status = ProjectionStatus::converged;
    Detail::check_knots(*this, z, lo, hi, r);
    evaluations += r.evaluations;
    return r;
  };
  // The edge's interval, searched from the edge and from inside (flat at a rest point).
  Detail::Solve best = polish_in(tau_min, tau_min, std::min(tau_min + h, T));
  {
    const Detail::Solve inside = polish_in(std::min(tau_min + 0.5 * h, T), tau_min,
                                           std::min(tau_min + h, T));
    if (inside.p.cost < best.p.cost) best = inside;
  }
  for (int k = 0; k < scan.count; ++k) {
    const double tau = Detail::sample_tau(*this, scan.cand[k].index);
    const Detail::Solve r = polish_in(tau, std::max(tau - h, tau_min), std::min(tau + h, T));
    if (r.p.cost < best.p.cost) best = r;
  }
  const bool certified = Detail::certify(*this, z, q, scan, best, evaluations, tau_min);
  Detail::end_status(*this, best, tau_min);

  ProjectionResult out = Detail::to_result(best);
  out.evaluations = evaluations;
  if (Detail::slow(*this, best.p)) out.status = ProjectionStatus::degenerate;
  if (!certified) out.status = ProjectionStatus::not_converged;
  return Detail::checked(*this, out, tau_min);
}

ProjectionResult Projector::project_warm(const Vec7& z, double tau_prev) const noexcept {
  if (!z.allFinite() || !std::isfinite(tau_prev)) return Detail::invalid(*this, tau_prev);
  const bool periodic = trajectory_.periodic();
  const double T = trajectory_.duration();
  double tau0 = tau_prev;
  double lo = tau0 - warm_window_, hi = tau0 + warm_window_;
  bool lo_end = false, hi_end = false;
  if (!periodic) {
    tau0 = std::min(std::max(tau0, 0.0), T);
    lo = tau0 - warm_window_;
    hi = tau0 + warm_window_;
    if (lo <= 0.0) {
      lo = 0.0;
      lo_end = true;
    }
    if (hi >= T) {
      hi = T;
      hi_end = true;
    }
  }
  Detail::Solve s =
      Detail::newton(*this, z, tau0, lo, hi, lo_end, hi_end, options_.max_iterations, true);
  bool accept = s.status != ProjectionStatus::not_converged;
  // A knot in the bracket: a one-sided limit there is not a critical point, which the tube
  // does not cover. Both sides are checked; one that beats the answer sends it to global, and
  // so does one off the answer's piece whose cost falls into its piece (a lower minimum there).
  if (accept && !knots_.empty()) {
    const double found = s.p.cost;
    bool descends = false;
    Detail::check_knots(*this, z, lo, hi, s, s.p.tau, &descends);
    if (s.p.cost < found || descends) accept = false;
  }
  const Detail::Point& p = s.p;
  const bool slow = Detail::slow(*this, p);
  // The yaw-wrap kink: where the yaw error can reach +-pi inside the bracket, the wrapped
  // cost has a second branch the tube does not cover.
  if (accept && std::abs(p.ey) + max_yaw_rate_ * (hi - lo) >= kPi) accept = false;
  // A strict minimum (a flat or concave point is not one), unless the curve stands still.
  if (accept && s.status == ProjectionStatus::converged && !slow &&
      !(p.H > kFlatHessian * (p.speed2 + std::abs(p.curvature))))
    accept = false;
  // Inside the local tube the strict local minimum is the global one: no far part of the
  // curve is as close and no second critical point lies on the near part (a check of the
  // table samples beside the answer adds nothing to it: tests/python/test_projection.py,
  // adversarial warm starts).
  if (accept && !(p.cost <= Detail::far_cost_at(*this, p.tau))) accept = false;


  // A P that couples yaw with p, v makes the wrapped cost jump where the yaw error crosses
  // +-pi, which the local certificates above do not cover: confirm globally.
  if (accept && yaw_coupled_) {
    const ProjectionResult g = project_global(z, tau_prev);
    if (g.cost < p.cost * (1.0 - Detail::tie_tolerance(*this))) accept = false;
  }
  if (!accept) {
    ProjectionResult out = project_global(z, tau_prev);
    out.evaluations += s.evaluations;
    // Keep the statuses a caller acts on; a plain success says where it came from.
    if (out.status == ProjectionStatus::converged) out.status = ProjectionStatus::fell_back_to_global;
    return Detail::checked(*this, out, tau_prev);
  }
  ProjectionResult out = Detail::to_result(s);
  if (slow) out.status = ProjectionStatus::degenerate;
  return Detail::checked(*this, out, tau_prev);
}

void Projector::project_sequence(const double* Z, int n, bool warm, double tau0,
                                 ProjectionResult* out, bool first_warm) const noexcept {
  if (Z == nullptr || out == nullptr || n <= 0) return;
  double tau = tau0;
  bool have_tau = first_warm && std::isfinite(tau0);  // a valid answer to warm-start from
  for (int i = 0; i < n; ++i) {
    const Vec7 z = Eigen::Map<const Vec7>(Z + static_cast<std::size_t>(i) * 7);
    if (!warm) {
      out[i] = project_global(z, tau0);
      continue;
    }
    out[i] = have_tau ? project_warm(z, tau) : project_global(z, tau0);
    if (out[i].status != ProjectionStatus::invalid_input) {
      tau = out[i].tau;
      have_tau = true;
    }
  }
}

}  // namespace manreg
