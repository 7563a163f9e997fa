// Maneuvers as flat-output curves (p(tau), psi(tau)) with derivatives up to snap.
// State and input references follow by differential flatness.
#pragma once

#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "manreg/config_error.hpp"
#include "manreg/feedback_linearization.hpp"
#include "manreg/model.hpp"
#include "manreg/real.hpp"
#include "manreg/types.hpp"
#include "manreg/vehicle.hpp"

namespace manreg {
inline namespace MANREG_ABI {

struct FlatOutput {
  Vec3 p = Vec3::Zero();  // position, NED
  Vec3 v = Vec3::Zero();  // and its derivatives up to snap
  Vec3 a = Vec3::Zero();
  Vec3 j = Vec3::Zero();
  Vec3 s = Vec3::Zero();
  Real yaw = 0.0;
  Real yaw_rate = 0.0;
  Real yaw_accel = 0.0;
};

// z_d(tau), z_d'(tau), z_d''(tau) with z = [p; v; psi]: all the projection needs.
struct StateJet {
  Vec7 z = Vec7::Zero();
  Vec7 dz = Vec7::Zero();
  Vec7 ddz = Vec7::Zero();
};

class Trajectory {
 public:
  enum class Kind : std::uint8_t { circle, line, lemniscate, piecewise_polynomial };
  static constexpr int kMaxDegree = 9;
  static constexpr int kCoefficients = kMaxDegree + 1;
  static constexpr int kChannels = 4;  // x, y, z, yaw

  // All factories validate their arguments and throw std::invalid_argument naming the bad one.
  // Every trajectory can be evaluated everywhere: each factory refuses a curve whose
  // position, yaw or any derivative up to snap can exceed kMaxMagnitude (SI units) anywhere
  // in its domain (for polynomials the bound sum_i |c_i| i!/(i-k)! T^(i-k) of each piece),
  // or whose duration is outside [kMinDuration, kMaxDuration].
  static constexpr Real kMaxMagnitude = 1e12;
  static constexpr Real kMinDuration = 1e-6;  // s
  static constexpr Real kMaxDuration = 1e7;   // s, about 116 days

  // Horizontal circle at constant speed, periodic. p(tau) = center + r [cos a, sin a, 0]
  // with a = phase + direction * (speed / r) tau; direction +1 turns from north to east
  // (clockwise seen from above), -1 the other way.
  static Trajectory circle(const Vec3& center, Real radius, Real speed, Real yaw = 0.0,
                           Real phase = 0.0, int direction = 1);
  // Straight segment from start to end at constant speed; finite.
  static Trajectory line(const Vec3& start, const Vec3& end, Real speed, Real yaw = 0.0);
  // At rest at `point` with heading `yaw`: finite of length `duration`, or periodic (any
  // period fits a constant; 1 s is used) when duration is inf.
  static Trajectory hover(const Vec3& point, Real yaw = 0.0,
                          Real duration = std::numeric_limits<Real>::infinity());
  // Lemniscate of Gerono, periodic: p = center + [ax sin(w tau), ay sin(2 w tau) / 2, 0],
  // w = 2 pi / period. It crosses itself at the centre at tau = 0 and period / 2.
  static Trajectory lemniscate(const Vec3& center, Real half_length_x, Real half_width_y,
                               Real period, Real yaw = 0.0);
  // A horizontal turn: from rest at `start`, accelerate along `heading` (rad from north)
  // to `speed` over `ramp_time`, go straight, turn by `turn_angle` (rad, +90 deg = to the
  // right seen from above) through a smooth corner of about `corner_radius`, go straight,
  // and stop at rest. `leg_in` and `leg_out` are the lengths from start to the corner
  // vertex and from the vertex to the end. Finite; piecewise polynomial, C^4 everywhere.
  static Trajectory turn(const Vec3& start, Real heading, Real turn_angle, Real speed, Real leg_in,
                         Real leg_out, Real corner_radius, Real ramp_time, Real yaw = 0.0);
  // Pieces of polynomials in local time, ascending powers, up to kMaxDegree.
  // coefficients has durations.size() * kChannels * kCoefficients entries, laid out
  // [piece][channel x, y, z, yaw][power]. Periodic curves must close with continuous state.
  static Trajectory piecewise_polynomial(const std::vector<Real>& durations,
                                         const std::vector<Real>& coefficients,
                                         bool periodic = false);
  // The same without throwing for a bad value: nullopt and `error` naming it.
  static std::optional<Trajectory> try_piecewise_polynomial(const std::vector<Real>& durations,
                                                            const std::vector<Real>& coefficients,
                                                            bool periodic, ConfigError& error);
  // A buffer of row_count Crazyswarm rows (MANREG_CRAZYSWARM_ROW = 33 doubles: duration, then
  // 8 ascending-power coefficients each of x, y, z, yaw, z-up), converted as
  // from_crazyswarm_csv converts a file. Errors name the row: "rows[1][5] = nan: ...".
  static constexpr int kCrazyswarmRow = 33;
  static Trajectory from_crazyswarm_rows(const double* rows, std::size_t row_count,
                                         const Vec3& offset_ned = Vec3::Zero(),
                                         Real max_gap = 1e-3);
  static std::optional<Trajectory> try_from_crazyswarm_rows(const double* rows,
                                                            std::size_t row_count,
                                                            const Vec3& offset_ned, Real max_gap,
                                                            ConfigError& error);
  // Crazyswarm / Crazyswarm2 uav_trajectory CSV (z-up: x forward, y left). Converted to
  // NED (x, -y, -z, -yaw) and then shifted by `offset_ned`. A piece that starts more than
  // `max_gap` (m) from where the previous one ended is an error naming both (inf: none).
  static Trajectory from_crazyswarm_csv(const std::string& path,
                                        const Vec3& offset_ned = Vec3::Zero(), Real max_gap = 1e-3);
  static Trajectory from_crazyswarm_text(const std::string& text,
                                         const Vec3& offset_ned = Vec3::Zero(),
                                         Real max_gap = 1e-3);
  // Interpolating quintic spline (C^4, not-a-knot ends) through user samples, finite.
  // times strictly increasing, at least 6 samples; yaw empty means yaw = 0.
  static Trajectory from_samples(const std::vector<Real>& times, const std::vector<Vec3>& positions,
                                 const std::vector<Real>& yaw = {});

  Kind kind() const noexcept { return kind_; }
  bool periodic() const noexcept { return periodic_; }
  // The period for a periodic curve, the length in time otherwise.
  Real duration() const noexcept { return duration_; }
  int piece_count() const noexcept { return static_cast<int>(durations_.size()); }
  const std::vector<Real>& piece_durations() const noexcept { return durations_; }
  const std::vector<Real>& piece_coefficients() const noexcept { return coefficients_; }

  // Periodic: tau modulo the period. Finite: tau outside [0, T] holds the end point at
  // rest (all derivatives zero), what a vehicle does when a maneuver is over.
  void evaluate(Real tau, FlatOutput& out) const noexcept;
  // The same up to the acceleration and the yaw rate, what a control law reads (jerk, snap
  // and yaw acceleration are zero): fewer derivatives to evaluate.
  void evaluate_law(Real tau, FlatOutput& out) const noexcept;
  void evaluate_state(Real tau, StateJet& out) const noexcept;
  Vec7 state(Real tau) const noexcept;
  // u_d(tau) = [f; roll; pitch; yaw_rate] by differential flatness (exact, no limits).
  AttitudeCommand input(const VehicleParams& vehicle, Real tau) const noexcept;

  // The same curve started late: tau -> this(tau0 + tau). A finite maneuver keeps what is
  // left after tau0 (tau0 in [0, duration - kMinDuration]); a periodic one starts its period
  // at tau0 (any finite tau0). Piecewise polynomials are cut at tau0 (within 1e-12 relative of
  // a break: at the break) and the cut piece re-expanded about it; a circle shifts its phase,
  // a line its start. A lemniscate cannot be shifted (std::invalid_argument).
  Trajectory starting_at(Real tau0) const;
  // omega_d(tau): the body rates of the reference attitude R_d = Rz(psi) Ry(pitch) Rx(roll)
  // of input(), exact from the jerk and the yaw rate: with b3 = R_d e3 = F / |F|,
  // F = g e3 - a, b3' = -(I - b3 b3^T) j / |F|, omega_x = -b2 . b3', omega_y = b1 . b3', and
  // omega_z from psi' = (sin(roll) omega_y + cos(roll) omega_z) / cos(pitch). Where the
  // reference asks for no thrust (F_z <= 0, input() levels the vehicle): [0, 0, psi'].
  Vec3 body_rate(const VehicleParams& vehicle, Real tau) const noexcept;
  // The rigid-body state exactly on the reference: p_d, v_d, R_d, omega_d at tau.
  RigidBodyState rigid_body_state(const VehicleParams& vehicle, Real tau) const noexcept;

 private:
  Trajectory() = default;
  // Throws std::invalid_argument (prefixed with `where`) unless the bounds above hold.
  void check_evaluable(const std::string& where) const;
  ConfigError evaluable_error(std::string_view where) const noexcept;  // the same, as a value
  // Position and yaw jets at tau already mapped into [0, T].
  void evaluate_inside(Real tau, FlatOutput& out) const noexcept;
  template <int Order, int YawOrder>
  void position_jet(Real tau, Vec3* d, Real* y) const noexcept;  // trajectory.cpp
  int find_piece(Real tau) const noexcept;

  Kind kind_ = Kind::line;
  bool periodic_ = false;
  Real duration_ = 0.0;
  // circle / line / lemniscate parameters
  Vec3 origin_ = Vec3::Zero();     // circle and lemniscate centre, line start
  Vec3 direction_ = Vec3::Zero();  // line unit direction
  Real radius_ = 0.0;              // circle radius
  Real rate_ = 0.0;                // circle signed angular rate, lemniscate w, line speed
  Real phase_ = 0.0;
  Real ax_ = 0.0, ay_ = 0.0;  // lemniscate half sizes
  Real yaw_ = 0.0;
  // piecewise polynomial data
  std::vector<Real> durations_;
  std::vector<Real> breaks_;  // size pieces + 1, breaks_[0] = 0
  std::vector<Real> coefficients_;
  // Coefficients evaluated per channel: one more than the highest power with a nonzero
  // coefficient in any piece (leading zeros add nothing to Horner's sums).
  int terms_ = kCoefficients;
};

}  // namespace MANREG_ABI
}  // namespace manreg
