// One controller for both schemes of the paper: the tracking law (eqs. 10-11, with
// optional integral action) and its maneuver-regulation form (eqs. 13-14). The gains
// are the same; only the time source differs: the clock, or the projection pi(z).
// A Controller is one flight: its reference time and the law's state, beside the shared,
// immutable ManeuverModel of its maneuver (trajectory, metric, tables).
#pragma once

#include <memory>
#include <optional>

#include "manreg/controller_config.hpp"
#include "manreg/feedback_linearization.hpp"
#include "manreg/gains.hpp"
#include "manreg/maneuver_model.hpp"
#include "manreg/projection.hpp"
#include "manreg/real.hpp"
#include "manreg/reference_time.hpp"
#include "manreg/status.hpp"
#include "manreg/trajectory.hpp"
#include "manreg/vehicle.hpp"

namespace manreg {
inline namespace MANREG_ABI {

struct ControlOutput {
  AttitudeCommand command{};  // thrust, roll, pitch, yaw rate
  Real tau = 0.0;             // the reference time used
  Vec7 z_ref = Vec7::Zero();  // z_d(tau)
  // rad, the heading an attitude interface (rotorpy's cmd_q, a firmware attitude setpoint)
  // should hold: psi_d(tau), beside command.yaw_rate.
  Real yaw_setpoint = 0.0;
  Vec4 mu = Vec4::Zero();           // virtual input asked for
  Vec4 mu_applied = Vec4::Zero();   // what the command achieves after limits
  Vec3 integral = Vec3::Zero();     // eta
  Vec3 feedforward = Vec3::Zero();  // m/s^2, disturbance feedforward f (mu_p -= f)
  Real lyapunov = 0.0;              // ||z - z_d(tau)||_P^2 (plus the integral terms with PID)
  ProjectionResult projection{};    // valid in maneuver regulation
  Status status = Status::ok;
};

class Controller {
 public:
  // Builds its own ManeuverModel. Throws std::invalid_argument for a bad configuration
  // (non-Hurwitz gains, bad vehicle).
  Controller(Trajectory trajectory, const ControllerConfig& config);
  // One more flight of a shared maneuver: builds nothing. Throws std::invalid_argument for a
  // null model.
  explicit Controller(std::shared_ptr<const ManeuverModel> model);
  // The same without throwing for a bad value (the embedded path, -fno-exceptions): nullopt
  // and `error` naming the value ("Gains.kp[1] = -2: ...").
  static std::optional<Controller> create(Trajectory trajectory, const ControllerConfig& config,
                                          ConfigError& error);
  static std::optional<Controller> create(std::shared_ptr<const ManeuverModel> model,
                                          ConfigError& error);

  // Restarts the maneuver at time t_start: tracking's clock starts there, maneuver
  // regulation projects globally on its next step, the integrator is cleared.
  void reset(Real t_start = 0.0) noexcept;
  // The same, and the start-up's global projection of z done now (at arming, outside the
  // control loop) so that the first step starts warm: a flight stack's worst step is then a
  // warm one unless the projection falls back. Non-finite z: Status::invalid_input, and the
  // first step searches globally itself.
  Status reset(Real t_start, const Vec7& z) noexcept;

  // One control step at time t from the measured z = [p; v; psi]. Allocation-free.
  // Non-finite z or t (or t so far from the start or the last step that the difference
  // overflows) writes a level hover command with Status::invalid_input. A step whose
  // outputs would not all be finite (overflow) writes the same hover with
  // Status::non_finite_output. Either way the state is left as it was: the next valid step
  // is a normal one. Invariant: every output is finite, whatever the status.
  Status step(Real t, const Vec7& z, ControlOutput& out) noexcept;

  const ManeuverModel& model() const noexcept { return *model_; }
  const std::shared_ptr<const ManeuverModel>& shared_model() const noexcept { return model_; }
  // The model's configuration with this controller's time source.
  ControllerConfig config() const;
  const Trajectory& trajectory() const noexcept { return model_->trajectory(); }
  const Projector& projector() const noexcept { return model_->projector(); }
  const LyapunovMetric& metric() const noexcept { return model_->metric(); }
  TimeSource time_source() const noexcept { return time_.source(); }
  // This controller's only: the shared model keeps its configuration.
  void set_time_source(TimeSource source) noexcept;
  // Path length of a finite maneuver from tau to its end (0 for a periodic one), m.
  Real remaining_length(Real tau) const noexcept;
  const ReferenceTime& reference_time() const noexcept { return time_; }

  // Every number in `out` is finite (the final guard of step).
  static bool output_finite(const ControlOutput& out) noexcept;

 private:
  // What the law remembers between steps (reset() clears it): the integrator, the
  // disturbance observer (see DisturbanceRejection) and the last step's values.
  struct LawState {
    Vec3 eta = Vec3::Zero();              // integrator, m s
    Vec3 estimate = Vec3::Zero();         // observer d_hat, m/s^2
    Vec3 v_prev = Vec3::Zero();           // measured velocity of the last step
    Vec3 mu_applied_prev = Vec3::Zero();  // mu_p applied since the last step
    Real speed_integral = 0.0;            // split_integrator: int (v - v_d) . t dt, m
    Real t_start = 0.0;
    Real t_prev = 0.0;
    bool integrate_prev = false;  // the last step allowed integration
    bool started = false;         // t_prev valid: integrate from it
  };

  // The disturbance feedforward f (mu_p -= f) of this step; advances the observer or the
  // along-path integral over dt, the interval just flown.
  Vec3 disturbance_feedforward(const Vec7& z, const FlatOutput& ref, const Vec3& e_v, Real dt,
                               Status& status) noexcept;
  // Remembers this step for the next (v, mu_applied, whether integrating is allowed) and
  // advances eta by dt e_p, clamped to integral_limit, when the law has it.
  void update_integrators(const Vec7& z, const Vec3& e_p, Real dt, Status command_status,
                          const Vec4& mu_applied, bool integral, Status& status) noexcept;
  // ||e||_P^2, plus the integrator's terms when the law has it.
  Real lyapunov(const Vec7& e, bool integral) const noexcept;
  // t and z finite, and t's distance to the start and the last step too.
  bool valid_input(Real t, const Vec7& z) const noexcept;
  // The level hover at m g with tau and z_ref of the last good step, and `status`.
  void write_safe_hover(ControlOutput& out, Status status) const noexcept;

  std::shared_ptr<const ManeuverModel> model_;
  ReferenceTime time_;  // tau: the clock, pi(z) with its progress rules, or a time law
  LawState law_;
};

}  // namespace MANREG_ABI
}  // namespace manreg
