// Trajectory factories: the analytic curves (circle, line, hover, lemniscate), piecewise
// polynomials, and turns built from Hermite pieces.
#include "manreg/trajectory.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <optional>
#include <string>
#include <vector>

#include "manreg/real.hpp"
#include "trajectory_internal.hpp"

namespace manreg {
inline namespace MANREG_ABI {

using namespace trajectory_internal;

namespace {

// The coefficients of the degree-9 polynomial on [0, T] with the given p..s at both ends
// (per channel, end[k] = k-th derivative).
void hermite9(Real T, const Real* start, const Real* end, Real* c) {
  // Normalized time x = t / T: q^(k) = T^k p^(k).
  Real q0[5], q1[5];
  Real Tk = 1.0;
  for (int k = 0; k < 5; ++k) {
    q0[k] = start[k] * Tk;
    q1[k] = end[k] * Tk;
    Tk *= T;
  }
  Real b[10];
  Real factorial = 1.0;
  for (int k = 0; k < 5; ++k) {
    b[k] = q0[k] / factorial;
    factorial *= (k + 1);
  }
  // Rows: k-th derivative at x = 1 of sum_i b_i x^i, unknowns b5..b9.
  Eigen::Matrix<Real, 5, 5> A;
  Eigen::Matrix<Real, 5, 1> rhs;
  for (int k = 0; k < 5; ++k) {
    Real known = 0.0;
    for (int i = k; i < 5; ++i) {
      Real f = 1.0;
      for (int m = 0; m < k; ++m) f *= (i - m);
      known += b[i] * f;
    }
    rhs(k) = q1[k] - known;
    for (int i = 5; i < 10; ++i) {
      Real f = 1.0;
      for (int m = 0; m < k; ++m) f *= (i - m);
      A(k, i - 5) = f;
    }
  }
  const Eigen::Matrix<Real, 5, 1> hi = A.fullPivLu().solve(rhs);
  for (int i = 5; i < 10; ++i) b[i] = hi(i - 5);
  Real Ti = 1.0;
  for (int i = 0; i < 10; ++i) {
    c[i] = b[i] / Ti;
    Ti *= T;
  }
}

// A 3-D Hermite piece: p, v, a, j, s at both ends, constant yaw.
void add_hermite_piece(PieceList& list, Real T, const Vec3 (&start)[5], const Vec3 (&end)[5],
                       Real yaw) {
  Real* piece = list.add(T);
  for (int ch = 0; ch < 3; ++ch) {
    Real s[5], e[5];
    for (int k = 0; k < 5; ++k) {
      s[k] = start[k](ch);
      e[k] = end[k](ch);
    }
    hermite9(T, s, e, piece + ch * kC);
  }
  piece[3 * kC] = yaw;
}

// Path length of a planar piece over [0, T] (composite Simpson on the speed, smooth).
Real piece_length(const Real* piece, Real T) {
  constexpr int n = 256;
  Real sum = 0.0;
  for (int i = 0; i <= n; ++i) {
    const Real t = T * i / n;
    Vec3 v;
    for (int ch = 0; ch < 3; ++ch) {
      Real d[2];
      horner_jet<1>(piece + ch * kC, t, d);
      v(ch) = d[1];
    }
    const Real w = (i == 0 || i == n) ? 1.0 : (i % 2 ? 4.0 : 2.0);
    sum += w * v.norm();
  }
  return sum * T / (3.0 * n);
}

void add_straight_piece(PieceList& list, const Vec3& from, const Vec3& velocity, Real T, Real yaw) {
  Real* piece = list.add(T);
  for (int ch = 0; ch < 3; ++ch) {
    piece[ch * kC] = from(ch);
    piece[ch * kC + 1] = velocity(ch);
  }
  piece[3 * kC] = yaw;
}

}  // namespace

// ---------------------------------------------------------------- analytic factories

Trajectory Trajectory::circle(const Vec3& center, Real radius, Real speed, Real yaw, Real phase,
                              int direction) {
  const std::string_view w = "circle";
  require_finite(w, "center", center);
  require_positive(w, "radius", radius);
  require_positive(w, "speed", speed);
  require_finite(w, "yaw", yaw);
  require_finite(w, "phase", phase);
  if (direction != 1 && direction != -1)
    fail_with(w, "direction must be +1 or -1, got ", direction);
  Trajectory t;
  t.kind_ = Kind::circle;
  t.periodic_ = true;
  t.origin_ = center;
  t.radius_ = radius;
  t.rate_ = direction * speed / radius;
  t.phase_ = phase;
  t.yaw_ = yaw;
  t.duration_ = 2.0 * kPi * radius / speed;
  detail::raise_if(t.evaluable_error(w));
  return t;
}

Trajectory Trajectory::line(const Vec3& start, const Vec3& end, Real speed, Real yaw) {
  const std::string_view w = "line";
  require_finite(w, "start", start);
  require_finite(w, "end", end);
  require_positive(w, "speed", speed);
  require_finite(w, "yaw", yaw);
  const Real length = (end - start).norm();
  if (!(length > 0.0) || !std::isfinite(length))
    fail_with(w, "end must differ from start (length ", detail::Shortest{length}, ")");
  Trajectory t;
  t.kind_ = Kind::line;
  t.periodic_ = false;
  t.origin_ = start;
  t.direction_ = (end - start) / length;
  t.rate_ = speed;
  t.yaw_ = yaw;
  t.duration_ = length / speed;
  detail::raise_if(t.evaluable_error(w));
  return t;
}

Trajectory Trajectory::hover(const Vec3& point, Real yaw, Real duration) {
  const std::string_view w = "hover";
  require_finite(w, "point", point);
  require_finite(w, "yaw", yaw);
  if (!(duration > 0.0))
    fail_with(w, "duration must be positive (inf: periodic), got ", detail::Shortest{duration});
  const bool periodic = std::isinf(duration);
  std::vector<Real> coefficients(kCh * kC, 0.0);
  for (int c = 0; c < 3; ++c) coefficients[c * kC] = point[c];
  coefficients[3 * kC] = yaw;
  return piecewise_polynomial({periodic ? Real(1) : duration}, coefficients, periodic);
}

Trajectory Trajectory::lemniscate(const Vec3& center, Real half_length_x, Real half_width_y,
                                  Real period, Real yaw) {
  const std::string_view w = "lemniscate";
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
  detail::raise_if(t.evaluable_error(w));
  return t;
}

// ---------------------------------------------------------------- piecewise polynomials

Trajectory Trajectory::piecewise_polynomial(const std::vector<Real>& durations,
                                            const std::vector<Real>& coefficients, bool periodic) {
  ConfigError e;
  std::optional<Trajectory> t = try_piecewise_polynomial(durations, coefficients, periodic, e);
  detail::raise_if(e);
  return std::move(*t);
}

std::optional<Trajectory> Trajectory::try_piecewise_polynomial(
    const std::vector<Real>& durations, const std::vector<Real>& coefficients, bool periodic,
    ConfigError& e) {
  using detail::Shortest;
  const std::string_view w = "piecewise_polynomial";
  detail::Message m;
  e = {};
  if (durations.empty()) {
    e = error(w, "durations", 0.0, m << "durations must not be empty");
    return std::nullopt;
  }
  for (std::size_t i = 0; i < durations.size(); ++i)
    if (!(std::isfinite(durations[i]) && durations[i] > 0.0)) {
      m << "durations[" << i << "] must be positive and finite, got " << Shortest{durations[i]};
      e = error(w, "durations", durations[i], m);
      return std::nullopt;
    }
  const std::size_t expected = durations.size() * kCh * kC;
  if (coefficients.size() != expected) {
    m << "coefficients must have " << expected << " entries (" << durations.size()
      << " pieces x 4 channels x 10 powers), got " << coefficients.size();
    e = error(w, "coefficients", static_cast<Real>(coefficients.size()), m);
    return std::nullopt;
  }
  for (std::size_t i = 0; i < coefficients.size(); ++i)
    if (!std::isfinite(coefficients[i])) {
      m << "coefficients[" << i << "] (piece " << i / (kCh * kC) << ", channel " << i / kC % kCh
        << ", power " << i % kC << ") must be finite, got " << Shortest{coefficients[i]};
      e = error(w, "coefficients", coefficients[i], m);
      return std::nullopt;
    }
  Trajectory t;
  t.kind_ = Kind::piecewise_polynomial;
  t.periodic_ = periodic;
  t.durations_ = durations;
  t.coefficients_ = coefficients;
  t.terms_ = 1;
  for (std::size_t i = 0; i < coefficients.size(); ++i)
    if (coefficients[i] != 0.0) t.terms_ = std::max(t.terms_, static_cast<int>(i % kC) + 1);
  t.breaks_.resize(durations.size() + 1);
  t.breaks_[0] = 0.0;
  for (std::size_t i = 0; i < durations.size(); ++i) t.breaks_[i + 1] = t.breaks_[i] + durations[i];
  t.duration_ = t.breaks_.back();
  if (!std::isfinite(t.duration_)) {
    e = error(w, "duration", t.duration_, m << "the total duration must be finite");
    return std::nullopt;
  }
  e = t.evaluable_error(w);
  if (!e.ok()) return std::nullopt;

  if (periodic) {
    // The state must close: p, v, a at the end equal those at the start; yaw modulo 2 pi.
    // The tolerance admits files printed with 6 decimals (Crazyswarm), not real gaps.
    FlatOutput first, last;
    t.evaluate_inside(0.0, first);
    t.evaluate_inside(t.duration_, last);
    const Vec3 ends[3][2] = {{first.p, last.p}, {first.v, last.v}, {first.a, last.a}};
    const char* names[3] = {"position", "velocity", "acceleration"};
    for (int k = 0; k < 3; ++k) {
      const Real scale = 1.0 + std::max(ends[k][0].norm(), ends[k][1].norm());
      const Real gap = (ends[k][0] - ends[k][1]).norm();
      if (!(gap <= 1e-4 * scale)) {
        m << "periodic curve does not close: " << names[k] << " jumps by " << Shortest{gap}
          << " across the wrap";
        e = error(w, names[k], gap, m);
        return std::nullopt;
      }
    }
    const Real yaw_gap = std::abs(wrap_angle(last.yaw - first.yaw));
    const Real rate_gap = std::abs(last.yaw_rate - first.yaw_rate);
    if (!(yaw_gap <= 1e-4) || !(rate_gap <= 1e-4 * (1.0 + std::abs(first.yaw_rate)))) {
      m << "periodic curve does not close: yaw jumps by " << Shortest{yaw_gap}
        << " rad, yaw rate by " << Shortest{rate_gap} << " rad/s across the wrap";
      e = error(w, "yaw", yaw_gap, m);
      return std::nullopt;
    }
  }
  return std::optional<Trajectory>(std::move(t));
}

// ---------------------------------------------------------------- turn

Trajectory Trajectory::turn(const Vec3& start, Real heading, Real turn_angle, Real speed,
                            Real leg_in, Real leg_out, Real corner_radius, Real ramp_time,
                            Real yaw) {
  const std::string_view w = "turn";
  require_finite(w, "start", start);
  require_finite(w, "heading", heading);
  require_finite(w, "turn_angle", turn_angle);
  const Real angle = std::abs(turn_angle);
  if (!(angle > 1e-9 && angle < kPi - 1e-6))
    fail_with(w, "turn_angle must satisfy 0 < |turn_angle| < pi, got ",
              detail::Shortest{turn_angle});
  require_positive(w, "speed", speed);
  require_positive(w, "leg_in", leg_in);
  require_positive(w, "leg_out", leg_out);
  require_positive(w, "corner_radius", corner_radius);
  require_positive(w, "ramp_time", ramp_time);
  require_finite(w, "yaw", yaw);

  // NED: heading 0 = north (+x), pi/2 = east (+y); a positive turn goes clockwise from above.
  const Vec3 d1(std::cos(heading), std::sin(heading), 0.0);
  const Vec3 d2(std::cos(heading + turn_angle), std::sin(heading + turn_angle), 0.0);
  const Real ramp_length = 0.5 * speed * ramp_time;        // symmetric speed ramp
  const Real cut = corner_radius * std::tan(0.5 * angle);  // vertex to corner ends
  const Real straight_in = leg_in - ramp_length - cut;
  const Real straight_out = leg_out - ramp_length - cut;
  const Real tol = by_scalar(1e-9, 1e-5f) * (1.0 + leg_in + leg_out);
  if (straight_in < -tol)
    fail_with(w, "leg_in = ", detail::Shortest{leg_in}, " is shorter than the ramp (",
              detail::Shortest{ramp_length}, ") plus the corner cut (", detail::Shortest{cut}, ")");
  if (straight_out < -tol)
    fail_with(w, "leg_out = ", detail::Shortest{leg_out}, " is shorter than the ramp (",
              detail::Shortest{ramp_length}, ") plus the corner cut (", detail::Shortest{cut}, ")");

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
  Real corner_time = corner_radius * angle / speed;
  {
    PieceList trial;
    for (int iteration = 0; iteration < 60; ++iteration) {
      trial = PieceList{};
      add_hermite_piece(trial, corner_time, corner_start, corner_end, yaw);
      const Real next = piece_length(trial.coefficients.data(), corner_time) / speed;
      const bool converged = std::abs(next - corner_time) <= by_scalar(1e-13, 1e-6f) * corner_time;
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

}  // namespace MANREG_ABI
}  // namespace manreg
