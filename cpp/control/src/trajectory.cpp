// Trajectory: its checks and its evaluation (Horner on polynomial pieces, closed forms for
// the analytic curves); a maneuver started late; the reference body rates.
#include "manreg/trajectory.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "cold.hpp"
#include "manreg/real.hpp"
#include "trajectory_internal.hpp"

namespace manreg {
inline namespace MANREG_ABI {

using namespace trajectory_internal;

namespace {

// sin x and cos x together, within about 1 ulp of std::sin / std::cos for |x| < 1e5 (the
// phases here are below 10): a quarter-turn reduction with pi/2 split in two (its high 33
// bits, so k * high is exact, and the rest), then Taylor series on |r| <= pi/4, whose
// truncation error (r^19 / 19!, r^18 / 18!) is below 1e-17. A third of glibc's sincos, which
// is two thirds of a circle's evaluation.
inline void sin_cos(Real x, Real& s, Real& c) noexcept {
  if (!(std::abs(x) < 1e5)) {
    s = std::sin(x);
    c = std::cos(x);
    return;
  }
  constexpr Real kTwoOverPi = 0.63661977236758134308;
#if defined(MANREG_CONTROL_FLOAT)
  // pi/2 to 8 bits: k * high is exact for |k| < 2^16 (|x| < 1e5) in float too.
  constexpr Real kHalfPiHigh = 1.5703125f;
  constexpr Real kHalfPiLow = 4.83826794896619231e-4f;  // pi/2 - kHalfPiHigh
#else
  constexpr Real kHalfPiHigh = 1.57079632673412561417e+00;  // pi/2 to 33 bits
  constexpr Real kHalfPiLow = 6.07710050650619224932e-11;   // pi/2 - kHalfPiHigh
#endif
  // The nearest quarter turn: |x * 2/pi| < 7e4, so an int holds it (a long long would cost
  // float a soft conversion on the M4F); ties may go either way, r stays within pi/4 + ulps.
  const Real q = x * kTwoOverPi;
  const int quadrant = static_cast<int>(q + (q < 0.0 ? -0.5 : 0.5));
  const Real k = static_cast<Real>(quadrant);
  const Real r = (x - k * kHalfPiHigh) - k * kHalfPiLow;
  const Real r2 = r * r;
#if defined(MANREG_CONTROL_FLOAT)
  // 1/n! up to r^11 and r^12: the truncation (r^13 / 13!, r^14 / 14!) is below 2e-11, far
  // under float's 6e-8.
  const Real sp =
      r + r * r2 *
              (-1.0 / 6 + r2 * (1.0 / 120 +
                                r2 * (-1.0 / 5040 + r2 * (1.0 / 362880 + r2 * (-1.0 / 39916800)))));
  const Real cp =
      1.0 +
      r2 * (-0.5 + r2 * (1.0 / 24 +
                         r2 * (-1.0 / 720 + r2 * (1.0 / 40320 + r2 * (-1.0 / 3628800 +
                                                                      r2 * (1.0 / 479001600))))));
#else
  // 1/n! for the odd (sin) and even (cos) powers.
  const Real sp =
      r +
      r * r2 *
          (-1.0 / 6 +
           r2 * (1.0 / 120 +
                 r2 * (-1.0 / 5040 +
                       r2 * (1.0 / 362880 + r2 * (-1.0 / 39916800 +
                                                  r2 * (1.0 / 6227020800.0 +
                                                        r2 * (-1.0 / 1307674368000.0 +
                                                              r2 * (1.0 / 355687428096000.0))))))));
  const Real cp =
      1.0 +
      r2 * (-0.5 +
            r2 * (1.0 / 24 +
                  r2 * (-1.0 / 720 +
                        r2 * (1.0 / 40320 + r2 * (-1.0 / 3628800 +
                                                  r2 * (1.0 / 479001600 +
                                                        r2 * (-1.0 / 87178291200.0 +
                                                              r2 * (1.0 / 20922789888000.0))))))));
#endif
  switch (quadrant & 3) {
    case 0:
      s = sp;
      c = cp;
      break;
    case 1:
      s = cp;
      c = -sp;
      break;
    case 2:
      s = -sp;
      c = -cp;
      break;
    default:
      s = -cp;
      c = sp;
      break;
  }
}

// d[k] = k-th derivative of c + r [cos a, sin a, 0], a = phase + w tau.
template <int Order>
inline void circle_jet(const Vec3& c, Real r, Real w, Real phase, Real tau, Vec3* d) noexcept {
  Real cx, sx;
  sin_cos(phase + w * tau, sx, cx);
  Real scale = r;
  for (int k = 0; k <= Order; ++k) {
    d[k] = Vec3(scale * cx, scale * sx, 0.0);
    const Real t = cx;  // differentiating rotates by +90 degrees
    cx = -sx;
    sx = t;
    scale *= w;
  }
  d[0] += c;
}

// d[k] = k-th derivative of c + [ax sin(w tau), ay sin(2 w tau) / 2, 0].
template <int Order>
inline void lemniscate_jet(const Vec3& c, Real ax, Real ay, Real w, Real tau, Vec3* d) noexcept {
  Real s1, c1;
  sin_cos(w * tau, s1, c1);
  Real s2 = 2.0 * s1 * c1, c2 = c1 * c1 - s1 * s1;
  Real k1 = ax, k2 = 0.5 * ay;
  for (int k = 0; k <= Order; ++k) {
    d[k] = Vec3(k1 * s1, k2 * s2, 0.0);
    Real t = s1;  // d/dt sin(x) = cos(x): (s, c) -> (c, -s)
    s1 = c1;
    c1 = -t;
    t = s2;
    s2 = c2;
    c2 = -t;
    k1 *= w;
    k2 *= 2.0 * w;
  }
  d[0] += c;
}

// x^n, n >= 0, for the construction-time bounds. std::pow(float, int) is the double pow
// (C++11 promotes it): the float build multiplies in float instead (no double libm, no
// soft double); the double build keeps std::pow (its results unchanged).
MANREG_COLD Real power(Real x, int n) noexcept {
#if defined(MANREG_CONTROL_FLOAT)
  Real r = 1.0;
  for (int i = 0; i < n; ++i) r *= x;
  return r;
#else
  return std::pow(x, n);
#endif
}

// The largest |d^k/dt^k| of sum_i c[i] t^i over t in [0, T], k = 0..4, can be at most
// sum_{i>=k} |c_i| i!/(i-k)! T^(i-k). Returns the largest of those bounds over k (inf when
// it overflows) and the order k where it is reached.
MANREG_COLD Real channel_bound(const Real* c, Real T, int& order) {
  Real worst = 0.0;
  order = 0;
  for (int k = 0; k <= 4; ++k) {
    Real bound = 0.0;
    for (int i = k; i < kC; ++i) {
      Real falling = 1.0;
      for (int m = 0; m < k; ++m) falling *= (i - m);
      bound += std::abs(c[i]) * falling * power(T, i - k);
    }
    if (!(bound <= worst)) {
      worst = bound;
      order = k;
    }
  }
  return worst;
}

const char* kChannelNames[kCh] = {"x", "y", "z", "yaw"};
const char* kOrderNames[5] = {"value", "first derivative", "second derivative", "third derivative",
                              "fourth derivative"};

}  // namespace

MANREG_COLD ConfigError trajectory_internal::piece_error(std::string_view where,
                                                         std::string_view what, const Real* piece,
                                                         Real T) noexcept {
  using detail::Shortest;
  if (!(T <= Trajectory::kMaxDuration)) {
    detail::Message m;
    m << what << ": duration " << Shortest{T} << " s is beyond the bound "
      << Shortest{Trajectory::kMaxDuration} << " s";
    return error(where, "duration", T, m);
  }
  for (int ch = 0; ch < kCh; ++ch) {
    int order = 0;
    const Real bound = channel_bound(piece + ch * kC, T, order);
    if (!(bound <= Trajectory::kMaxMagnitude)) {
      Real largest = 0.0;
      for (int i = 0; i < kC; ++i) largest = std::max(largest, std::abs(piece[ch * kC + i]));
      detail::Message m;
      m << what << ", channel " << kChannelNames[ch] << ": its " << kOrderNames[order]
        << " can reach " << Shortest{bound} << " over the piece's " << Shortest{T}
        << " s (largest |coefficient| " << Shortest{largest} << "), beyond the bound "
        << Shortest{Trajectory::kMaxMagnitude} << " that keeps evaluation finite";
      return error(where, kChannelNames[ch], bound, m);
    }
  }
  return {};
}

MANREG_COLD void trajectory_internal::check_piece(const std::string& where, const std::string& what,
                                                  const Real* piece, Real T) {
  detail::raise_if(piece_error(where, what, piece, T));
}

MANREG_COLD void Trajectory::check_evaluable(const std::string& where) const {
  detail::raise_if(evaluable_error(where));
}

MANREG_COLD ConfigError Trajectory::evaluable_error(std::string_view where) const noexcept {
  using detail::Shortest;
  if (!(duration_ >= kMinDuration && duration_ <= kMaxDuration)) {
    detail::Message m;
    m << "duration " << Shortest{duration_} << " s must be in [" << Shortest{kMinDuration} << ", "
      << Shortest{kMaxDuration} << "] s";
    return error(where, "duration", duration_, m);
  }
  ConfigError e;
  auto bounded = [&](const char* name, Real value) {
    if (!e.ok() || value <= kMaxMagnitude) return;
    detail::Message m;
    m << name << " can reach " << Shortest{value} << ", beyond the bound "
      << Shortest{kMaxMagnitude} << " that keeps evaluation finite";
    e = error(where, name, value, m);
  };
  bounded("|yaw|", std::abs(yaw_));
  const Real w = std::abs(rate_);
  switch (kind_) {
    case Kind::circle:
      bounded("|position|", origin_.norm() + radius_);
      for (int k = 1; k <= 4; ++k) bounded(kOrderNames[k], radius_ * power(w, k));
      break;
    case Kind::lemniscate:
      bounded("|position|", origin_.norm() + ax_ + ay_);
      for (int k = 1; k <= 4; ++k)
        bounded(kOrderNames[k], ax_ * power(w, k) + 0.5 * ay_ * power(2.0 * w, k));
      break;
    case Kind::line:
      bounded("|position|", origin_.norm() + w * duration_);
      bounded("speed", w);
      break;
    case Kind::piecewise_polynomial:
    default:
      for (std::size_t i = 0; i < durations_.size() && e.ok(); ++i) {
        detail::Message what;
        what << "piece " << i;
        e = piece_error(where, what.view(), coefficients_.data() + i * kCh * kC, durations_[i]);
      }
      break;
  }
  return e;
}

// ---------------------------------------------------------------- evaluation

int Trajectory::find_piece(Real tau) const noexcept {
  // Pieces i covers [breaks_[i], breaks_[i+1]); the last one also holds its right end.
  const auto first = breaks_.begin() + 1;
  const auto last = breaks_.end() - 1;
  return static_cast<int>(std::upper_bound(first, last, tau) - first);
}

namespace {

// The jets of the three position channels (orders 0..Order) and of yaw (0..YawOrder) of one
// piece, c laid out [channel][power], over its first `terms` powers: the synthetic division
// of horner_jet, the four channels in one loop over the powers, unrolled (the accumulators
// rotate through registers, no copy before a fused multiply-add), the powers at or above
// `terms` skipped: a piece of degree 7 costs 8 rounds, not kC. Leading zero coefficients
// would leave every accumulator at zero: skipping them gives the same bits.
template <int Order, int YawOrder>
inline void piece_jet(const Real* c, int terms, Real t, Vec3* d, Real* y) noexcept {
  Real ax[Order + 1] = {}, ay[Order + 1] = {}, az[Order + 1] = {}, aw[YawOrder + 1] = {};
#pragma GCC unroll 16
  for (int i = kC - 1; i >= 0; --i) {
    if (i >= terms) continue;
#pragma GCC unroll 8
    for (int k = Order; k >= 1; --k) {
      ax[k] = ax[k] * t + ax[k - 1];
      ay[k] = ay[k] * t + ay[k - 1];
      az[k] = az[k] * t + az[k - 1];
    }
#pragma GCC unroll 8
    for (int k = YawOrder; k >= 1; --k) aw[k] = aw[k] * t + aw[k - 1];
    ax[0] = ax[0] * t + c[i];
    ay[0] = ay[0] * t + c[kC + i];
    az[0] = az[0] * t + c[2 * kC + i];
    aw[0] = aw[0] * t + c[3 * kC + i];
  }
  Real factorial = 1.0;
#pragma GCC unroll 8
  for (int k = 0; k <= Order; ++k) {
    d[k] = Vec3(ax[k] * factorial, ay[k] * factorial, az[k] * factorial);
    if (k <= YawOrder) y[k] = aw[k] * factorial;
    factorial *= static_cast<Real>(k + 1);
  }
}

}  // namespace

// d[k] = k-th derivative of the position, k <= Order; y = yaw and its derivatives up to
// YawOrder (at most 2); tau already mapped into [0, T]. One body for every jet order.
template <int Order, int YawOrder>
inline void Trajectory::position_jet(Real tau, Vec3* d, Real* y) const noexcept {
  y[0] = yaw_;
  for (int k = 1; k <= YawOrder; ++k) y[k] = 0.0;
  switch (kind_) {
    case Kind::circle:
      circle_jet<Order>(origin_, radius_, rate_, phase_, tau, d);
      break;
    case Kind::lemniscate:
      lemniscate_jet<Order>(origin_, ax_, ay_, rate_, tau, d);
      break;
    case Kind::line:
      d[0] = origin_ + (rate_ * tau) * direction_;
      d[1] = rate_ * direction_;
      for (int k = 2; k <= Order; ++k) d[k] = Vec3::Zero();
      break;
    case Kind::piecewise_polynomial:
    default: {
      const int i = find_piece(tau);
      const Real local = tau - breaks_[i];
      const Real* c = coefficients_.data() + static_cast<std::size_t>(i) * kCh * kC;
      piece_jet<Order, YawOrder>(c, terms_, local, d, y);
      break;
    }
  }
}

void Trajectory::evaluate_inside(Real tau, FlatOutput& out) const noexcept {
  Vec3 d[5];
  Real y[3];
  position_jet<4, 2>(tau, d, y);
  out.p = d[0];
  out.v = d[1];
  out.a = d[2];
  out.j = d[3];
  out.s = d[4];
  out.yaw = y[0];
  out.yaw_rate = y[1];
  out.yaw_accel = y[2];
}

namespace {

// Maps tau into [0, T]. Returns false when a finite curve is outside it (hold at rest).
// Non-finite tau maps to the start so that it never spreads NaN.
inline bool map_tau(Real& tau, Real T, bool periodic) noexcept {
  if (std::isnan(tau)) {
    tau = 0.0;
    return true;
  }
  if (periodic) {
    if (!std::isfinite(tau)) {
      tau = 0.0;
      return true;
    }
    if (tau < 0.0 || tau >= T) {
      tau -= T * std::floor(tau / T);
      if (!(tau >= 0.0 && tau < T)) tau = 0.0;  // rounding at the wrap
    }
    return true;
  }
  if (tau < 0.0) {
    tau = 0.0;
    return false;
  }
  if (tau > T) {
    tau = T;
    return false;
  }
  return true;
}

}  // namespace

void Trajectory::evaluate(Real tau, FlatOutput& out) const noexcept {
  const bool inside = map_tau(tau, duration_, periodic_);
  evaluate_inside(tau, out);
  if (!inside) {
    out.v.setZero();
    out.a.setZero();
    out.j.setZero();
    out.s.setZero();
    out.yaw_rate = 0.0;
    out.yaw_accel = 0.0;
  }
}

void Trajectory::evaluate_law(Real tau, FlatOutput& out) const noexcept {
  const bool inside = map_tau(tau, duration_, periodic_);
  Vec3 d[3];
  Real y[2];
  position_jet<2, 1>(tau, d, y);
  out.p = d[0];
  out.v = inside ? d[1] : Vec3::Zero();
  out.a = inside ? d[2] : Vec3::Zero();
  out.j.setZero();
  out.s.setZero();
  out.yaw = y[0];
  out.yaw_rate = inside ? y[1] : 0.0;
  out.yaw_accel = 0.0;
}

void Trajectory::evaluate_state(Real tau, StateJet& out) const noexcept {
  const bool inside = map_tau(tau, duration_, periodic_);
  Vec3 d[4];
  Real y[3];
  position_jet<3, 2>(tau, d, y);
  if (!inside) {
    d[1] = d[2] = d[3] = Vec3::Zero();
    y[1] = y[2] = 0.0;
  }
  for (int i = 0; i < 3; ++i) {
    out.z(i) = d[0](i);
    out.z(i + 3) = out.dz(i) = d[1](i);
    out.dz(i + 3) = out.ddz(i) = d[2](i);
    out.ddz(i + 3) = d[3](i);
  }
  out.z(6) = y[0];
  out.dz(6) = y[1];
  out.ddz(6) = y[2];
}

Vec7 Trajectory::state(Real tau) const noexcept {
  StateJet jet;
  evaluate_state(tau, jet);
  return jet.z;
}

AttitudeCommand Trajectory::input(const VehicleParams& vehicle, Real tau) const noexcept {
  StateJet jet;
  evaluate_state(tau, jet);
  AttitudeCommand u;
  const Vec4 mu(jet.dz(3), jet.dz(4), jet.dz(5), jet.dz(6));  // [a_d; yaw_rate_d]
  feedback_linearize_exact(vehicle, jet.z(zi::psi), mu, u);
  return u;
}

// ---------------------------------------------------------------- started late, body rates

namespace {

// The coefficients of p(s0 + s) in s from those of p(s), ascending powers: Horner's synthetic
// division by (s - s0), repeated (c'_j = sum_{k >= j} c_k binom(k, j) s0^(k - j)).
void shift_polynomial(const Real* c, Real s0, Real* out) noexcept {
  for (int k = 0; k < kC; ++k) out[k] = c[k];
  for (int j = 0; j < kC - 1; ++j)
    for (int k = kC - 2; k >= j; --k) out[k] += s0 * out[k + 1];
}

}  // namespace

MANREG_COLD Trajectory Trajectory::starting_at(Real tau0) const {
  const std::string_view where = "Trajectory::starting_at: tau0";
  detail::require(std::isfinite(tau0), where, tau0, "must be finite");
  if (!periodic_)
    detail::require(tau0 >= 0.0 && tau0 <= duration_ - kMinDuration, where, tau0,
                    "must be in [0, duration - kMinDuration] on a finite maneuver");
  if (periodic_) tau0 -= duration_ * std::floor(tau0 / duration_);
  if (!(tau0 >= 0.0 && tau0 < duration_)) tau0 = 0.0;  // rounding at the wrap
  switch (kind_) {
    case Kind::circle: {
      Trajectory t = *this;
      t.phase_ = phase_ + rate_ * tau0;
      return t;
    }
    case Kind::line: {
      Trajectory t = *this;
      t.origin_ = origin_ + (rate_ * tau0) * direction_;
      t.duration_ = duration_ - tau0;
      return t;
    }
    case Kind::lemniscate:
      detail::reject(where, tau0, "a lemniscate has no phase to shift");
    case Kind::piecewise_polynomial:
    default:
      break;
  }
  const int pieces = piece_count();
  int i = find_piece(tau0);
  Real s0 = tau0 - breaks_[i];
  if (durations_[i] - s0 <=
      by_scalar(1e-12, 1e-6f) * std::max<Real>(1.0, durations_[i])) {  // on a break
    i = (i + 1) % pieces;
    s0 = 0.0;
  }
  const auto piece = [this](int k) {
    return coefficients_.data() + static_cast<std::size_t>(k) * kCh * kC;
  };
  std::vector<Real> durations;
  std::vector<Real> coefficients;
  const auto append = [&](int k, Real duration, Real shift) {
    durations.push_back(duration);
    Real c[kCh * kC];
    for (int ch = 0; ch < kCh; ++ch) shift_polynomial(piece(k) + ch * kC, shift, c + ch * kC);
    coefficients.insert(coefficients.end(), c, c + kCh * kC);
  };
  append(i, durations_[i] - s0, s0);
  for (int k = i + 1; k < pieces; ++k) append(k, durations_[k], 0.0);
  if (periodic_) {
    for (int k = 0; k < i; ++k) append(k, durations_[k], 0.0);
    if (s0 > 0.0) append(i, s0, 0.0);
  }
  return piecewise_polynomial(durations, coefficients, periodic_);
}

Vec3 Trajectory::body_rate(const VehicleParams& vehicle, Real tau) const noexcept {
  FlatOutput f;
  evaluate(tau, f);
  const Vec3 F = vehicle.gravity * Vec3::UnitZ() - f.a;
  const AttitudeCommand u = input(vehicle, tau);
  if (!(F.z() > 0.0) || !F.allFinite()) return {0.0, 0.0, f.yaw_rate};
  const Mat3 R = rotation_from_rpy(u.roll, u.pitch, f.yaw);
  const Real norm = F.norm();
  const Vec3 b3 = F / norm;
  const Vec3 db3 = -(f.j - b3 * b3.dot(f.j)) / norm;
  const Real wx = -R.col(1).dot(db3);
  const Real wy = R.col(0).dot(db3);
  const Real wz = (std::cos(u.pitch) * f.yaw_rate - std::sin(u.roll) * wy) / std::cos(u.roll);
  return {wx, wy, wz};
}

RigidBodyState Trajectory::rigid_body_state(const VehicleParams& vehicle, Real tau) const noexcept {
  const Vec7 z = state(tau);
  const AttitudeCommand u = input(vehicle, tau);
  RigidBodyState x;
  x.p = z.head<3>();
  x.v = z.segment<3>(3);
  x.R = rotation_from_rpy(u.roll, u.pitch, z(6));
  x.omega = body_rate(vehicle, tau);
  return x;
}

}  // namespace MANREG_ABI
}  // namespace manreg
