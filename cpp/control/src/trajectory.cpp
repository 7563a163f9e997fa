// Trajectory: analytic curves and piecewise polynomials, evaluated with Horner.
#include "manreg/trajectory.hpp"

#include "require.hpp"

#include <Eigen/Dense>
#include <Eigen/Sparse>
#include <Eigen/SparseLU>
#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "require.hpp"

namespace manreg {

namespace {

constexpr int kC = Trajectory::kCoefficients;
constexpr int kCh = Trajectory::kChannels;

// The checks of this file (require.hpp) say "Trajectory::<where>: <what>", numbers in their
// shortest form (1e+200, not 9.9999999999999997e+199).
std::string num(double x) { return detail::shortest(x); }

[[noreturn]] void fail(const std::string& where, const std::string& what) {
  detail::fail("Trajectory::", where, ": ", what);
}

void require_finite(const std::string& where, const char* name, double x) {
  if (!std::isfinite(x)) fail(where, std::string(name) + " must be finite, got " + num(x));
}

void require_positive(const std::string& where, const char* name, double x) {
  if (!(std::isfinite(x) && x > 0.0))
    fail(where, std::string(name) + " must be positive and finite, got " + num(x));
}

void require_finite(const std::string& where, const char* name, const Vec3& v) {
  if (!v.allFinite())
    fail(where, std::string(name) + " must be finite, got [" + num(v.x()) + ", " + num(v.y()) +
                    ", " + num(v.z()) + "]");
}

// Value and derivatives 0..Order of sum_i c[i] t^i by repeated synthetic division:
// acc[k] ends as the k-th Taylor coefficient at t.
template <int Order>
inline void horner_jet(const double* c, double t, double* d) noexcept {
  double acc[Order + 1] = {};
  for (int i = kC - 1; i >= 0; --i) {
    for (int k = Order; k >= 1; --k) acc[k] = acc[k] * t + acc[k - 1];
    acc[0] = acc[0] * t + c[i];
  }
  double factorial = 1.0;
  for (int k = 0; k <= Order; ++k) {
    d[k] = acc[k] * factorial;
    factorial *= static_cast<double>(k + 1);
  }
}

// sin x and cos x together, within about 1 ulp of std::sin / std::cos for |x| < 1e5 (the
// phases here are below 10): a quarter-turn reduction with pi/2 split in two (its high 33
// bits, so k * high is exact, and the rest), then Taylor series on |r| <= pi/4, whose
// truncation error (r^19 / 19!, r^18 / 18!) is below 1e-17. A third of glibc's sincos, which
// is two thirds of a circle's evaluation.
inline void sin_cos(double x, double& s, double& c) noexcept {
  if (!(std::abs(x) < 1e5)) {
    s = std::sin(x);
    c = std::cos(x);
    return;
  }
  constexpr double kTwoOverPi = 0.63661977236758134308;
  constexpr double kHalfPiHigh = 1.57079632673412561417e+00;  // pi/2 to 33 bits
  constexpr double kHalfPiLow = 6.07710050650619224932e-11;   // pi/2 - kHalfPiHigh
  const double k = std::nearbyint(x * kTwoOverPi);
  const double r = (x - k * kHalfPiHigh) - k * kHalfPiLow;
  const double r2 = r * r;
  // 1/n! for the odd (sin) and even (cos) powers.
  const double sp =
      r + r * r2 *
              (-1.0 / 6 + r2 * (1.0 / 120 + r2 * (-1.0 / 5040 + r2 * (1.0 / 362880 +
              r2 * (-1.0 / 39916800 + r2 * (1.0 / 6227020800.0 + r2 * (-1.0 / 1307674368000.0 +
              r2 * (1.0 / 355687428096000.0))))))));
  const double cp =
      1.0 + r2 * (-0.5 + r2 * (1.0 / 24 + r2 * (-1.0 / 720 + r2 * (1.0 / 40320 +
            r2 * (-1.0 / 3628800 + r2 * (1.0 / 479001600 + r2 * (-1.0 / 87178291200.0 +
            r2 * (1.0 / 20922789888000.0))))))));
  switch (static_cast<long long>(k) & 3) {
    case 0: s = sp; c = cp; break;
    case 1: s = cp; c = -sp; break;
    case 2: s = -sp; c = -cp; break;
    default: s = -cp; c = sp; break;
  }
}

// d[k] = k-th derivative of c + r [cos a, sin a, 0], a = phase + w tau.
template <int Order>
inline void circle_jet(const Vec3& c, double r, double w, double phase, double tau,
                       Vec3* d) noexcept {
  double cx, sx;
  sin_cos(phase + w * tau, sx, cx);
  double scale = r;
  for (int k = 0; k <= Order; ++k) {
    d[k] = Vec3(scale * cx, scale * sx, 0.0);
    const double t = cx;  // differentiating rotates by +90 degrees
    cx = -sx;
    sx = t;
    scale *= w;
  }
  d[0] += c;
}

// d[k] = k-th derivative of c + [ax sin(w tau), ay sin(2 w tau) / 2, 0].
template <int Order>
inline void lemniscate_jet(const Vec3& c, double ax, double ay, double w, double tau,
                           Vec3* d) noexcept {
  double s1, c1;
  sin_cos(w * tau, s1, c1);
  double s2 = 2.0 * s1 * c1, c2 = c1 * c1 - s1 * s1;
  double k1 = ax, k2 = 0.5 * ay;
  for (int k = 0; k <= Order; ++k) {
    d[k] = Vec3(k1 * s1, k2 * s2, 0.0);
    double t = s1;  // d/dt sin(x) = cos(x): (s, c) -> (c, -s)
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

// The coefficients of the degree-9 polynomial on [0, T] with the given p..s at both ends
// (per channel, end[k] = k-th derivative).
void hermite9(double T, const double* start, const double* end, double* c) {
  // Normalized time x = t / T: q^(k) = T^k p^(k).
  double q0[5], q1[5];
  double Tk = 1.0;
  for (int k = 0; k < 5; ++k) {
    q0[k] = start[k] * Tk;
    q1[k] = end[k] * Tk;
    Tk *= T;
  }
  double b[10];
  double factorial = 1.0;
  for (int k = 0; k < 5; ++k) {
    b[k] = q0[k] / factorial;
    factorial *= (k + 1);
  }
  // Rows: k-th derivative at x = 1 of sum_i b_i x^i, unknowns b5..b9.
  Eigen::Matrix<double, 5, 5> A;
  Eigen::Matrix<double, 5, 1> rhs;
  for (int k = 0; k < 5; ++k) {
    double known = 0.0;
    for (int i = k; i < 5; ++i) {
      double f = 1.0;
      for (int m = 0; m < k; ++m) f *= (i - m);
      known += b[i] * f;
    }
    rhs(k) = q1[k] - known;
    for (int i = 5; i < 10; ++i) {
      double f = 1.0;
      for (int m = 0; m < k; ++m) f *= (i - m);
      A(k, i - 5) = f;
    }
  }
  const Eigen::Matrix<double, 5, 1> hi = A.fullPivLu().solve(rhs);
  for (int i = 5; i < 10; ++i) b[i] = hi(i - 5);
  double Ti = 1.0;
  for (int i = 0; i < 10; ++i) {
    c[i] = b[i] / Ti;
    Ti *= T;
  }
}

// Builder for piecewise polynomials: appends pieces in order.
struct PieceList {
  std::vector<double> durations;
  std::vector<double> coefficients;

  double* add(double duration) {
    durations.push_back(duration);
    coefficients.resize(coefficients.size() + kCh * kC, 0.0);
    return coefficients.data() + coefficients.size() - kCh * kC;
  }
};

// A 3-D Hermite piece: p, v, a, j, s at both ends, constant yaw.
void add_hermite_piece(PieceList& list, double T, const Vec3 (&start)[5], const Vec3 (&end)[5],
                       double yaw) {
  double* piece = list.add(T);
  for (int ch = 0; ch < 3; ++ch) {
    double s[5], e[5];
    for (int k = 0; k < 5; ++k) {
      s[k] = start[k](ch);
      e[k] = end[k](ch);
    }
    hermite9(T, s, e, piece + ch * kC);
  }
  piece[3 * kC] = yaw;
}

// Path length of a planar piece over [0, T] (composite Simpson on the speed, smooth).
double piece_length(const double* piece, double T) {
  constexpr int n = 256;
  double sum = 0.0;
  for (int i = 0; i <= n; ++i) {
    const double t = T * i / n;
    Vec3 v;
    for (int ch = 0; ch < 3; ++ch) {
      double d[2];
      horner_jet<1>(piece + ch * kC, t, d);
      v(ch) = d[1];
    }
    const double w = (i == 0 || i == n) ? 1.0 : (i % 2 ? 4.0 : 2.0);
    sum += w * v.norm();
  }
  return sum * T / (3.0 * n);
}

void add_straight_piece(PieceList& list, const Vec3& from, const Vec3& velocity, double T,
                        double yaw) {
  double* piece = list.add(T);
  for (int ch = 0; ch < 3; ++ch) {
    piece[ch * kC] = from(ch);
    piece[ch * kC + 1] = velocity(ch);
  }
  piece[3 * kC] = yaw;
}

// The largest |d^k/dt^k| of sum_i c[i] t^i over t in [0, T], k = 0..4, can be at most
// sum_{i>=k} |c_i| i!/(i-k)! T^(i-k). Returns the largest of those bounds over k (inf when
// it overflows) and the order k where it is reached.
double channel_bound(const double* c, double T, int& order) {
  double worst = 0.0;
  order = 0;
  for (int k = 0; k <= 4; ++k) {
    double bound = 0.0;
    for (int i = k; i < kC; ++i) {
      double falling = 1.0;
      for (int m = 0; m < k; ++m) falling *= (i - m);
      bound += std::abs(c[i]) * falling * std::pow(T, i - k);
    }
    if (!(bound <= worst)) {
      worst = bound;
      order = k;
    }
  }
  return worst;
}

const char* kChannelNames[kCh] = {"x", "y", "z", "yaw"};
const char* kOrderNames[5] = {"value", "first derivative", "second derivative",
                              "third derivative", "fourth derivative"};

// One polynomial piece: its duration within the bounds and each channel's jet within
// kMaxMagnitude. `what` names the piece in the message ("piece 3", "file.csv:7").
void check_piece(const std::string& where, const std::string& what, const double* piece,
                 double T) {
  if (!(T <= Trajectory::kMaxDuration))
    fail(where, what + ": duration " + num(T) + " s is beyond the bound " +
                    num(Trajectory::kMaxDuration) + " s");
  for (int ch = 0; ch < kCh; ++ch) {
    int order = 0;
    const double bound = channel_bound(piece + ch * kC, T, order);
    if (!(bound <= Trajectory::kMaxMagnitude)) {
      double largest = 0.0;
      for (int i = 0; i < kC; ++i) largest = std::max(largest, std::abs(piece[ch * kC + i]));
      fail(where, what + ", channel " + kChannelNames[ch] + ": its " + kOrderNames[order] +
                      " can reach " + num(bound) + " over the piece's " + num(T) +
                      " s (largest |coefficient| " + num(largest) +
                      "), beyond the bound " + num(Trajectory::kMaxMagnitude) +
                      " that keeps evaluation finite");
    }
  }
}

}  // namespace

void Trajectory::check_evaluable(const std::string& where) const {
  if (!(duration_ >= kMinDuration && duration_ <= kMaxDuration))
    fail(where, "duration " + num(duration_) + " s must be in [" + num(kMinDuration) + ", " +
                    num(kMaxDuration) + "] s");
  auto bounded = [&](const char* name, double value) {
    if (!(value <= kMaxMagnitude))
      fail(where, std::string(name) + " can reach " + num(value) + ", beyond the bound " +
                      num(kMaxMagnitude) + " that keeps evaluation finite");
  };
  bounded("|yaw|", std::abs(yaw_));
  const double w = std::abs(rate_);
  switch (kind_) {
    case Kind::circle:
      bounded("|position|", origin_.norm() + radius_);
      for (int k = 1; k <= 4; ++k) bounded(kOrderNames[k], radius_ * std::pow(w, k));
      break;
    case Kind::lemniscate:
      bounded("|position|", origin_.norm() + ax_ + ay_);
      for (int k = 1; k <= 4; ++k)
        bounded(kOrderNames[k], ax_ * std::pow(w, k) + 0.5 * ay_ * std::pow(2.0 * w, k));
      break;
    case Kind::line:
      bounded("|position|", origin_.norm() + w * duration_);
      bounded("speed", w);
      break;
    case Kind::piecewise_polynomial:
    default:
      for (std::size_t i = 0; i < durations_.size(); ++i)
        check_piece(where, "piece " + std::to_string(i),
                    coefficients_.data() + i * kCh * kC, durations_[i]);
      break;
  }
}

// ---------------------------------------------------------------- analytic factories

Trajectory Trajectory::circle(const Vec3& center, double radius, double speed, double yaw,
                              double phase, int direction) {
  const std::string w = "circle";
  require_finite(w, "center", center);
  require_positive(w, "radius", radius);
  require_positive(w, "speed", speed);
  require_finite(w, "yaw", yaw);
  require_finite(w, "phase", phase);
  if (direction != 1 && direction != -1)
    fail(w, "direction must be +1 or -1, got " + std::to_string(direction));
  Trajectory t;
  t.kind_ = Kind::circle;
  t.periodic_ = true;
  t.origin_ = center;
  t.radius_ = radius;
  t.rate_ = direction * speed / radius;
  t.phase_ = phase;
  t.yaw_ = yaw;
  t.duration_ = 2.0 * kPi * radius / speed;
  t.check_evaluable(w);
  return t;
}

Trajectory Trajectory::line(const Vec3& start, const Vec3& end, double speed, double yaw) {
  const std::string w = "line";
  require_finite(w, "start", start);
  require_finite(w, "end", end);
  require_positive(w, "speed", speed);
  require_finite(w, "yaw", yaw);
  const double length = (end - start).norm();
  if (!(length > 0.0) || !std::isfinite(length))
    fail(w, "end must differ from start (length " + num(length) + ")");
  Trajectory t;
  t.kind_ = Kind::line;
  t.periodic_ = false;
  t.origin_ = start;
  t.direction_ = (end - start) / length;
  t.rate_ = speed;
  t.yaw_ = yaw;
  t.duration_ = length / speed;
  t.check_evaluable(w);
  return t;
}

Trajectory Trajectory::hover(const Vec3& point, double yaw, double duration) {
  const std::string w = "hover";
  require_finite(w, "point", point);
  require_finite(w, "yaw", yaw);
  if (!(duration > 0.0)) fail(w, "duration must be positive (inf: periodic), got " + num(duration));
  const bool periodic = std::isinf(duration);
  std::vector<double> coefficients(kCh * kC, 0.0);
  for (int c = 0; c < 3; ++c) coefficients[c * kC] = point[c];
  coefficients[3 * kC] = yaw;
  return piecewise_polynomial({periodic ? 1.0 : duration}, coefficients, periodic);
}

Trajectory Trajectory::lemniscate(const Vec3& center, double half_length_x, double half_width_y,
                                  double period, double yaw) {
  const std::string w = "lemniscate";
  require_finite(w, "center", center);
  require_positive(w, "half_length_x", half_length_x);
  require_positive(w, "half_width_y", half_width_y);
  require_positive(w, "period", period);
  require_finite(w, "yaw", yaw);
  Trajectory t;
  t.kind_ = Kind::lemniscate;
  t.periodic_ = true;
  t.origin_ = center;
  t.ax_ = half_length_x;
  t.ay_ = half_width_y;
  t.rate_ = 2.0 * kPi / period;
  t.yaw_ = yaw;
  t.duration_ = period;
  t.check_evaluable(w);
  return t;
}

// ---------------------------------------------------------------- piecewise polynomials

Trajectory Trajectory::piecewise_polynomial(const std::vector<double>& durations,
                                            const std::vector<double>& coefficients,
                                            bool periodic) {
  const std::string w = "piecewise_polynomial";
  if (durations.empty()) fail(w, "durations must not be empty");
  for (std::size_t i = 0; i < durations.size(); ++i)
    if (!(std::isfinite(durations[i]) && durations[i] > 0.0))
      fail(w, "durations[" + std::to_string(i) + "] must be positive and finite, got " +
                  num(durations[i]));
  const std::size_t expected = durations.size() * kCh * kC;
  if (coefficients.size() != expected)
    fail(w, "coefficients must have " + std::to_string(expected) + " entries (" +
                std::to_string(durations.size()) + " pieces x 4 channels x 10 powers), got " +
                std::to_string(coefficients.size()));
  for (std::size_t i = 0; i < coefficients.size(); ++i)
    if (!std::isfinite(coefficients[i]))
      fail(w, "coefficients[" + std::to_string(i) + "] (piece " + std::to_string(i / (kCh * kC)) +
                  ", channel " + std::to_string(i / kC % kCh) + ", power " +
                  std::to_string(i % kC) + ") must be finite, got " + num(coefficients[i]));
  Trajectory t;
  t.kind_ = Kind::piecewise_polynomial;
  t.periodic_ = periodic;
  t.durations_ = durations;
  t.coefficients_ = coefficients;
  t.breaks_.resize(durations.size() + 1);
  t.breaks_[0] = 0.0;
  for (std::size_t i = 0; i < durations.size(); ++i)
    t.breaks_[i + 1] = t.breaks_[i] + durations[i];
  t.duration_ = t.breaks_.back();
  if (!std::isfinite(t.duration_)) fail(w, "the total duration must be finite");
  t.check_evaluable(w);

  if (periodic) {
    // The state must close: p, v, a at the end equal those at the start; yaw modulo 2 pi.
    // The tolerance admits files printed with 6 decimals (Crazyswarm), not real gaps.
    FlatOutput first, last;
    t.evaluate_inside(0.0, first);
    t.evaluate_inside(t.duration_, last);
    const Vec3 ends[3][2] = {{first.p, last.p}, {first.v, last.v}, {first.a, last.a}};
    const char* names[3] = {"position", "velocity", "acceleration"};
    for (int k = 0; k < 3; ++k) {
      const double scale = 1.0 + std::max(ends[k][0].norm(), ends[k][1].norm());
      const double gap = (ends[k][0] - ends[k][1]).norm();
      if (!(gap <= 1e-4 * scale))
        fail(w, std::string("periodic curve does not close: ") + names[k] + " jumps by " +
                    num(gap) + " across the wrap");
    }
    const double yaw_gap = std::abs(wrap_angle(last.yaw - first.yaw));
    const double rate_gap = std::abs(last.yaw_rate - first.yaw_rate);
    if (!(yaw_gap <= 1e-4) || !(rate_gap <= 1e-4 * (1.0 + std::abs(first.yaw_rate))))
      fail(w, "periodic curve does not close: yaw jumps by " + num(yaw_gap) +
                  " rad, yaw rate by " + num(rate_gap) + " rad/s across the wrap");
  }
  return t;
}

// ---------------------------------------------------------------- turn

Trajectory Trajectory::turn(const Vec3& start, double heading, double turn_angle, double speed,
                            double leg_in, double leg_out, double corner_radius,
                            double ramp_time, double yaw) {
  const std::string w = "turn";
  require_finite(w, "start", start);
  require_finite(w, "heading", heading);
  require_finite(w, "turn_angle", turn_angle);
  const double angle = std::abs(turn_angle);
  if (!(angle > 1e-9 && angle < kPi - 1e-6))
    fail(w, "turn_angle must satisfy 0 < |turn_angle| < pi, got " + num(turn_angle));
  require_positive(w, "speed", speed);
  require_positive(w, "leg_in", leg_in);
  require_positive(w, "leg_out", leg_out);
  require_positive(w, "corner_radius", corner_radius);
  require_positive(w, "ramp_time", ramp_time);
  require_finite(w, "yaw", yaw);

  // NED: heading 0 = north (+x), pi/2 = east (+y); a positive turn goes clockwise from above.
  const Vec3 d1(std::cos(heading), std::sin(heading), 0.0);
  const Vec3 d2(std::cos(heading + turn_angle), std::sin(heading + turn_angle), 0.0);
  const double ramp_length = 0.5 * speed * ramp_time;  // symmetric speed ramp
  const double cut = corner_radius * std::tan(0.5 * angle);  // vertex to corner ends
  const double straight_in = leg_in - ramp_length - cut;
  const double straight_out = leg_out - ramp_length - cut;
  const double tol = 1e-9 * (1.0 + leg_in + leg_out);
  if (straight_in < -tol)
    fail(w, "leg_in = " + num(leg_in) + " is shorter than the ramp (" + num(ramp_length) +
                ") plus the corner cut (" + num(cut) + ")");
  if (straight_out < -tol)
    fail(w, "leg_out = " + num(leg_out) + " is shorter than the ramp (" + num(ramp_length) +
                ") plus the corner cut (" + num(cut) + ")");

  const Vec3 vertex = start + leg_in * d1;
  const Vec3 finish = vertex + leg_out * d2;
  const Vec3 zero = Vec3::Zero();
  PieceList list;

  // Ramp up from rest.
  const Vec3 ramp_in_end = start + ramp_length * d1;
  add_hermite_piece(list, ramp_time, {start, zero, zero, zero, zero},
                    {ramp_in_end, speed * d1, zero, zero, zero}, yaw);
  if (straight_in > tol)
    add_straight_piece(list, ramp_in_end, speed * d1, straight_in / speed, yaw);
  // Corner: a Hermite piece between the tangent points of the arc of radius corner_radius.
  // Zero acceleration at its ends makes it longer than the arc (it lies between the arc and
  // the vertex), so the duration starts from the arc's and is then fitted to the piece's
  // own length: the mean speed is `speed`, and the speed stays within ~1% of it (90 deg).
  const Vec3 corner_in = vertex - cut * d1;
  const Vec3 corner_out = vertex + cut * d2;
  const Vec3 corner_start[5] = {corner_in, speed * d1, zero, zero, zero};
  const Vec3 corner_end[5] = {corner_out, speed * d2, zero, zero, zero};
  double corner_time = corner_radius * angle / speed;
  {
    PieceList trial;
    for (int iteration = 0; iteration < 60; ++iteration) {
      trial = PieceList{};
      add_hermite_piece(trial, corner_time, corner_start, corner_end, yaw);
      const double next = piece_length(trial.coefficients.data(), corner_time) / speed;
      const bool converged = std::abs(next - corner_time) <= 1e-13 * corner_time;
      corner_time = next;  // contraction: the length grows slowly with the duration
      if (converged) break;
    }
  }
  add_hermite_piece(list, corner_time, corner_start, corner_end, yaw);
  if (straight_out > tol)
    add_straight_piece(list, corner_out, speed * d2, straight_out / speed, yaw);
  // Ramp down to rest.
  const Vec3 ramp_out_start = finish - ramp_length * d2;
  add_hermite_piece(list, ramp_time, {ramp_out_start, speed * d2, zero, zero, zero},
                    {finish, zero, zero, zero, zero}, yaw);

  return piecewise_polynomial(list.durations, list.coefficients, false);
}

// ---------------------------------------------------------------- Crazyswarm CSV

namespace {

// Bytes: a Crazyswarm file of a million pieces (a few hundred times the largest known) fits.
constexpr std::uintmax_t kMaxCsvBytes = std::uintmax_t{256} << 20;

void require_gap(const std::string& w, double max_gap) {
  if (std::isnan(max_gap) || max_gap < 0.0)
    fail(w, "max_gap = " + num(max_gap) + ": must be >= 0 (inf: no check)");
}

Trajectory parse_crazyswarm(const std::string& text, const std::string& source,
                            const Vec3& offset, double max_gap, const std::string& w) {
  auto where = [&](int line) { return source + ":" + std::to_string(line); };
  std::vector<double> durations;
  std::vector<double> coefficients;
  std::istringstream in(text);
  std::string line;
  int line_number = 0;
  bool header_seen = false;
  std::vector<double> row;
  row.reserve(40);
  std::vector<int> piece_lines;
  while (std::getline(in, line)) {
    ++line_number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const std::size_t hash = line.find('#');
    if (hash != std::string::npos) line.erase(hash);
    if (line.find_first_not_of(" \t") == std::string::npos) continue;

    // Split on commas; trailing empty fields (a trailing comma) are tolerated.
    std::vector<std::string> fields;
    std::size_t pos = 0;
    while (true) {
      const std::size_t comma = line.find(',', pos);
      const std::size_t count = comma == std::string::npos ? std::string::npos : comma - pos;
      const std::string f = line.substr(pos, count);
      const std::size_t b = f.find_first_not_of(" \t");
      const std::size_t e = f.find_last_not_of(" \t");
      fields.push_back(b == std::string::npos ? std::string() : f.substr(b, e - b + 1));
      if (comma == std::string::npos) break;
      pos = comma + 1;
    }
    while (!fields.empty() && fields.back().empty()) fields.pop_back();

    row.clear();
    bool numeric = true;
    std::string bad;
    for (const std::string& f : fields) {
      double x = 0.0;
      const char* first = f.data();
      const char* last = f.data() + f.size();
      if (!f.empty() && *first == '+') ++first;
      const auto r = std::from_chars(first, last, x);
      if (f.empty() || r.ec != std::errc() || r.ptr != last) {
        numeric = false;
        bad = f;
        break;
      }
      row.push_back(x);
    }
    if (!numeric) {
      if (!header_seen && durations.empty()) {  // the header row
        header_seen = true;
        continue;
      }
      fail(w, where(line_number) + ": non-numeric token '" + bad + "'");
    }
    header_seen = true;
    if (row.size() != 33)
      fail(w, where(line_number) + ": line " + std::to_string(line_number) + " has " +
                  std::to_string(row.size()) +
                  " numbers, expected 33 (duration + 4 x 8 coefficients)");
    for (std::size_t i = 0; i < row.size(); ++i)
      if (!std::isfinite(row[i]))
        fail(w, where(line_number) + ": value " + std::to_string(i + 1) + " is not finite");
    if (!(row[0] > 0.0))
      fail(w, where(line_number) + ": duration must be positive, got " + num(row[0]));
    durations.push_back(row[0]);
    piece_lines.push_back(line_number);
    const std::size_t base = coefficients.size();
    coefficients.resize(base + kCh * kC, 0.0);
    // z-up (x forward, y left, z up) to NED: x, -y, -z, -yaw.
    const double sign[4] = {1.0, -1.0, -1.0, -1.0};
    for (int ch = 0; ch < 4; ++ch)
      for (int k = 0; k < 8; ++k) coefficients[base + ch * kC + k] = sign[ch] * row[1 + ch * 8 + k];
    for (int ch = 0; ch < 3; ++ch) coefficients[base + ch * kC] += offset(ch);
    check_piece(w, where(line_number), coefficients.data() + base, row[0]);
  }
  if (durations.empty()) fail(w, source + ": no trajectory pieces found");
  // Each piece must start where the previous one ended (files round to 1e-5 m or so):
  // across a jump no controller can follow, and the projection stays before it.
  for (std::size_t i = 0; i + 1 < durations.size(); ++i) {
    Vec3 end, start;
    for (int ch = 0; ch < 3; ++ch) {
      const double* c = coefficients.data() + i * kCh * kC + ch * kC;
      double x = 0.0;
      for (int k = kC - 1; k >= 0; --k) x = x * durations[i] + c[k];
      end(ch) = x;
      start(ch) = coefficients[(i + 1) * kCh * kC + ch * kC];
    }
    const double gap = (start - end).norm();
    if (gap > max_gap) {
      std::ostringstream g;
      g.precision(3);
      g << gap;
      fail(w, where(piece_lines[i + 1]) + ": piece " + std::to_string(i + 2) + " starts " +
                  g.str() + " m from where piece " + std::to_string(i + 1) +
                  " ends (a jump in position; max_gap = " + num(max_gap) +
                  " m, raise it to load the file anyway)");
    }
  }
  return Trajectory::piecewise_polynomial(durations, coefficients, false);
}

}  // namespace

Trajectory Trajectory::from_crazyswarm_csv(const std::string& path, const Vec3& offset_ned,
                                           double max_gap) {
  require_finite("from_crazyswarm_csv", "offset_ned", offset_ned);
  require_gap("from_crazyswarm_csv", max_gap);
  const std::string w = "from_crazyswarm_csv";
  // Only a regular file of bounded size: a FIFO would block, /dev/zero never ends.
  std::error_code error;
  const auto status = std::filesystem::status(path, error);
  if (error || !std::filesystem::exists(status))
    fail(w, "cannot open file '" + path + "'" + (error ? ": " + error.message() : ""));
  if (std::filesystem::is_directory(status)) fail(w, "'" + path + "' is a directory, not a file");
  if (!std::filesystem::is_regular_file(status))
    fail(w, "'" + path + "' is not a regular file (a FIFO, socket or device is not read)");
  const auto size = std::filesystem::file_size(path, error);
  if (error) fail(w, "cannot read the size of '" + path + "': " + error.message());
  if (size > kMaxCsvBytes)
    fail(w, "'" + path + "' has " + std::to_string(size) + " bytes, more than the " +
                std::to_string(kMaxCsvBytes) + " a trajectory file may have");
  std::ifstream file(path, std::ios::binary);
  if (!file) fail(w, "cannot open file '" + path + "'");
  std::string text(static_cast<std::size_t>(size), '\0');
  file.read(text.data(), static_cast<std::streamsize>(size));
  text.resize(static_cast<std::size_t>(file.gcount()));
  return parse_crazyswarm(text, path, offset_ned, max_gap, w);
}

Trajectory Trajectory::from_crazyswarm_text(const std::string& text, const Vec3& offset_ned,
                                            double max_gap) {
  require_finite("from_crazyswarm_text", "offset_ned", offset_ned);
  require_gap("from_crazyswarm_text", max_gap);
  return parse_crazyswarm(text, "<text>", offset_ned, max_gap, "from_crazyswarm_text");
}

// ---------------------------------------------------------------- sampled spline

namespace {

constexpr int kSplineDegree = 5;

// Nonzero B-spline basis functions of degree p on interval `span` (knots[span] <= x <
// knots[span+1]) and their derivatives up to n: ders[k][j] is the k-th derivative of
// B_{span-p+j}. The NURBS Book, algorithm A2.3.
void basis_derivatives(const std::vector<double>& knots, int span, double x, int n,
                       double ders[kSplineDegree + 1][kSplineDegree + 1]) {
  constexpr int p = kSplineDegree;
  double ndu[p + 1][p + 1];
  double left[p + 1], right[p + 1];
  ndu[0][0] = 1.0;
  for (int j = 1; j <= p; ++j) {
    left[j] = x - knots[span + 1 - j];
    right[j] = knots[span + j] - x;
    double saved = 0.0;
    for (int r = 0; r < j; ++r) {
      ndu[j][r] = right[r + 1] + left[j - r];
      const double temp = ndu[r][j - 1] / ndu[j][r];
      ndu[r][j] = saved + right[r + 1] * temp;
      saved = left[j - r] * temp;
    }
    ndu[j][j] = saved;
  }
  for (int j = 0; j <= p; ++j) ders[0][j] = ndu[j][p];
  double a[2][p + 1];
  for (int r = 0; r <= p; ++r) {
    int s1 = 0, s2 = 1;
    a[0][0] = 1.0;
    for (int k = 1; k <= n; ++k) {
      double d = 0.0;
      const int rk = r - k, pk = p - k;
      if (r >= k) {
        a[s2][0] = a[s1][0] / ndu[pk + 1][rk];
        d = a[s2][0] * ndu[rk][pk];
      }
      const int j1 = rk >= -1 ? 1 : -rk;
      const int j2 = (r - 1 <= pk) ? k - 1 : p - r;
      for (int j = j1; j <= j2; ++j) {
        a[s2][j] = (a[s1][j] - a[s1][j - 1]) / ndu[pk + 1][rk + j];
        d += a[s2][j] * ndu[rk + j][pk];
      }
      if (r <= pk) {
        a[s2][k] = -a[s1][k - 1] / ndu[pk + 1][r];
        d += a[s2][k] * ndu[r][pk];
      }
      ders[k][r] = d;
      std::swap(s1, s2);
    }
  }
  double factor = p;
  for (int k = 1; k <= n; ++k) {
    for (int j = 0; j <= p; ++j) ders[k][j] *= factor;
    factor *= (p - k);
  }
  for (int k = n + 1; k <= p; ++k)
    for (int j = 0; j <= p; ++j) ders[k][j] = 0.0;
}

// The span index for x in [knots[p], knots[m - p - 1]]; the last span holds the right end.
int find_span(const std::vector<double>& knots, int n_basis, double x) {
  constexpr int p = kSplineDegree;
  if (x >= knots[n_basis]) return n_basis - 1;
  const auto it = std::upper_bound(knots.begin() + p, knots.begin() + n_basis + 1, x);
  return static_cast<int>(it - knots.begin()) - 1;
}

}  // namespace

Trajectory Trajectory::from_samples(const std::vector<double>& times,
                                    const std::vector<Vec3>& positions,
                                    const std::vector<double>& yaw) {
  const std::string w = "from_samples";
  constexpr int p = kSplineDegree;
  const int n = static_cast<int>(times.size());
  if (n < p + 1) fail(w, "times needs at least 6 samples, got " + std::to_string(n));
  if (positions.size() != times.size())
    fail(w, "positions has " + std::to_string(positions.size()) + " samples, times has " +
                std::to_string(n));
  if (!yaw.empty() && yaw.size() != times.size())
    fail(w, "yaw has " + std::to_string(yaw.size()) + " samples, times has " + std::to_string(n) +
                " (give none or one per time)");
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(times[i]))
      fail(w, "times[" + std::to_string(i) + "] must be finite, got " + num(times[i]));
    if (i > 0 && !(times[i] > times[i - 1]))
      fail(w, "times must be strictly increasing, but times[" + std::to_string(i) + "] = " +
                  num(times[i]) + " <= times[" + std::to_string(i - 1) +
                  "] = " + num(times[i - 1]));
    if (!positions[i].allFinite()) fail(w, "positions[" + std::to_string(i) + "] must be finite");
    if (!yaw.empty() && !std::isfinite(yaw[i]))
      fail(w, "yaw[" + std::to_string(i) + "] must be finite, got " + num(yaw[i]));
  }
  // Local time from the first sample keeps the numbers well scaled.
  std::vector<double> t(n);
  for (int i = 0; i < n; ++i) t[i] = times[i] - times[0];

  // Not-a-knot (odd degree): interior knots at the samples except the two next to each end.
  std::vector<double> knots;
  knots.reserve(n + p + 1);
  for (int i = 0; i <= p; ++i) knots.push_back(t[0]);
  for (int i = (p + 1) / 2; i <= n - 1 - (p + 1) / 2; ++i) knots.push_back(t[i]);
  for (int i = 0; i <= p; ++i) knots.push_back(t[n - 1]);
  // knots.size() == n + p + 1: n basis functions.

  // Interpolation matrix B_j(t_i): at most p + 1 nonzeros per row, banded.
  std::vector<Eigen::Triplet<double>> entries;
  entries.reserve(static_cast<std::size_t>(n) * (p + 1));
  double ders[p + 1][p + 1];
  for (int i = 0; i < n; ++i) {
    const int span = find_span(knots, n, t[i]);
    basis_derivatives(knots, span, t[i], 0, ders);
    for (int j = 0; j <= p; ++j)
      if (ders[0][j] != 0.0) entries.emplace_back(i, span - p + j, ders[0][j]);
  }
  Eigen::SparseMatrix<double> B(n, n);
  B.setFromTriplets(entries.begin(), entries.end());
  B.makeCompressed();
  Eigen::SparseLU<Eigen::SparseMatrix<double>> lu;
  lu.compute(B);
  if (lu.info() != Eigen::Success) fail(w, "the interpolation system is singular");

  // Right-hand sides: x, y, z and unwrapped yaw.
  Eigen::MatrixXd rhs(n, kCh);
  double unwrapped = yaw.empty() ? 0.0 : yaw[0];
  for (int i = 0; i < n; ++i) {
    rhs.block<1, 3>(i, 0) = positions[i].transpose();
    if (!yaw.empty() && i > 0) unwrapped += wrap_angle(yaw[i] - yaw[i - 1]);
    rhs(i, 3) = unwrapped;
  }
  const Eigen::MatrixXd control = lu.solve(rhs);
  if (lu.info() != Eigen::Success || !control.allFinite())
    fail(w, "the interpolation system could not be solved (samples too unevenly spaced?)");

  // Each knot interval becomes a piece: Taylor coefficients at its left end.
  PieceList list;
  for (int span = p; span < n; ++span) {
    const double a = knots[span], b = knots[span + 1];
    if (!(b > a)) continue;
    basis_derivatives(knots, span, a, p, ders);
    double* piece = list.add(b - a);
    double factorial = 1.0;
    for (int k = 0; k <= p; ++k) {
      for (int ch = 0; ch < kCh; ++ch) {
        double d = 0.0;
        for (int j = 0; j <= p; ++j) d += ders[k][j] * control(span - p + j, ch);
        piece[ch * kC + k] = d / factorial;
      }
      factorial *= (k + 1);
    }
  }
  return piecewise_polynomial(list.durations, list.coefficients, false);
}

// ---------------------------------------------------------------- evaluation

int Trajectory::find_piece(double tau) const noexcept {
  // Pieces i covers [breaks_[i], breaks_[i+1]); the last one also holds its right end.
  const auto first = breaks_.begin() + 1;
  const auto last = breaks_.end() - 1;
  return static_cast<int>(std::upper_bound(first, last, tau) - first);
}

// d[k] = k-th derivative of the position, k <= Order; y = yaw and its first two
// derivatives; tau already mapped into [0, T]. One body for every jet order.
template <int Order>
inline void Trajectory::position_jet(double tau, Vec3* d, double* y) const noexcept {
  y[0] = yaw_;
  y[1] = y[2] = 0.0;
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
      const double local = tau - breaks_[i];
      const double* c = coefficients_.data() + static_cast<std::size_t>(i) * kCh * kC;
      double ch[Order + 1];
      for (int axis = 0; axis < 3; ++axis) {
        horner_jet<Order>(c + axis * kC, local, ch);
        for (int k = 0; k <= Order; ++k) d[k](axis) = ch[k];
      }
      horner_jet<2>(c + 3 * kC, local, y);
      break;
    }
  }
}

void Trajectory::evaluate_inside(double tau, FlatOutput& out) const noexcept {
  Vec3 d[5];
  double y[3];
  position_jet<4>(tau, d, y);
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
inline bool map_tau(double& tau, double T, bool periodic) noexcept {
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

void Trajectory::evaluate(double tau, FlatOutput& out) const noexcept {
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

void Trajectory::evaluate_state(double tau, StateJet& out) const noexcept {
  const bool inside = map_tau(tau, duration_, periodic_);
  Vec3 d[4];
  double y[3];
  position_jet<3>(tau, d, y);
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

Vec7 Trajectory::state(double tau) const noexcept {
  StateJet jet;
  evaluate_state(tau, jet);
  return jet.z;
}

AttitudeCommand Trajectory::input(const VehicleParams& vehicle, double tau) const noexcept {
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
void shift_polynomial(const double* c, double s0, double* out) noexcept {
  for (int k = 0; k < kC; ++k) out[k] = c[k];
  for (int j = 0; j < kC - 1; ++j)
    for (int k = kC - 2; k >= j; --k) out[k] += s0 * out[k + 1];
}

}  // namespace

Trajectory Trajectory::starting_at(double tau0) const {
  const std::string where = "Trajectory::starting_at: tau0";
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
  double s0 = tau0 - breaks_[i];
  if (durations_[i] - s0 <= 1e-12 * std::max(1.0, durations_[i])) {  // on a break
    i = (i + 1) % pieces;
    s0 = 0.0;
  }
  const auto piece = [this](int k) { return coefficients_.data() + static_cast<std::size_t>(k) * kCh * kC; };
  std::vector<double> durations;
  std::vector<double> coefficients;
  const auto append = [&](int k, double duration, double shift) {
    durations.push_back(duration);
    double c[kCh * kC];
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

Vec3 Trajectory::body_rate(const VehicleParams& vehicle, double tau) const noexcept {
  FlatOutput f;
  evaluate(tau, f);
  const Vec3 F = vehicle.gravity * Vec3::UnitZ() - f.a;
  const AttitudeCommand u = input(vehicle, tau);
  if (!(F.z() > 0.0) || !F.allFinite()) return {0.0, 0.0, f.yaw_rate};
  const Mat3 R = rotation_from_rpy(u.roll, u.pitch, f.yaw);
  const double norm = F.norm();
  const Vec3 b3 = F / norm;
  const Vec3 db3 = -(f.j - b3 * b3.dot(f.j)) / norm;
  const double wx = -R.col(1).dot(db3);
  const double wy = R.col(0).dot(db3);
  const double wz = (std::cos(u.pitch) * f.yaw_rate - std::sin(u.roll) * wy) / std::cos(u.roll);
  return {wx, wy, wz};
}

RigidBodyState Trajectory::rigid_body_state(const VehicleParams& vehicle, double tau) const noexcept {
  const Vec7 z = state(tau);
  const AttitudeCommand u = input(vehicle, tau);
  RigidBodyState x;
  x.p = z.head<3>();
  x.v = z.segment<3>(3);
  x.R = rotation_from_rpy(u.roll, u.pitch, z(6));
  x.omega = body_rate(vehicle, tau);
  return x;
}

}  // namespace manreg
