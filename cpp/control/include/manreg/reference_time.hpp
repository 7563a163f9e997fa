// The reference time tau of a controller: where on its maneuver the reference z_d(tau) is.
// Tracking and maneuver regulation share one control law; they differ only here. Five laws:
//   clock         tau = t - t_start (trajectory tracking)
//   projection    tau = pi(z) with the progress rules: rest speed, branch hysteresis (in the
//                 projector), max rewind, arrival (maneuver regulation, the paper's eq. 13)
//   time_stretch  PX4's trajectory generator: tau' = min(s_xy, s_z), s = 1 - clamp(e / e_max)
//                 while the vehicle is behind the reference, so tau stops above e_max
//   leash         tau runs with the clock, but never more than leash_time ahead of pi(z)
//   update_law    the maneuvering update law of Skjetne, Fossen and Kokotovic (2004):
//                 tau' = 1 - mu dV/dtau (V the controller's Lyapunov function), bounded
// Sources and parameters: docs/time-laws.md.
#pragma once

#include <cstdint>
#include <memory>

#include "manreg/gains.hpp"
#include "manreg/projection.hpp"
#include "manreg/real.hpp"
#include "manreg/status.hpp"
#include "manreg/trajectory.hpp"

namespace manreg {
inline namespace MANREG_ABI {

class ArcLengthTable;
class ManeuverModel;

enum class TimeSource : std::uint8_t {
  clock,         // trajectory tracking: tau = t - t_start
  projection,    // maneuver regulation: tau = pi(z)
  time_stretch,  // PX4: tau' scaled down linearly with the position error, 0 above its limit
  leash,         // clock, at most leash_time ahead of pi(z)
  update_law,    // tau' = 1 - mu dV/dtau (Skjetne, Fossen, Kokotovic 2004), bounded
};

const char* to_string(TimeSource source) noexcept;  // "clock", "projection", ...

// The fields of ControllerConfig the reference time reads (copied at construction).
struct ReferenceTimeRules {
  TimeSource source = TimeSource::projection;
  bool project_with_integral = true;  // with integral gains, project z + S eta
  bool integral = false;              // the gains have integral action
  Real rest_speed = 0.02;             // m/s
  Real branch_hysteresis = 0.05;      // m (applied by the projector: with_branch_hysteresis)
  Real max_rewind = 1.0;              // s
  Real arrival_radius = 0.05;         // m
  Real stretch_xy_error_max = 2.0;    // m, 0 = no horizontal stretch
  Real stretch_z_error_max = 1.0;     // m, 0 = no vertical stretch
  Real leash_time = 0.5;              // s
  Real update_gain = 10.0;            // mu, s per unit of V
  Real update_rate_max = 2.0;         // tau' in [0, update_rate_max]
};

// The branch-hysteresis rule: the projector keeps the part of the curve it is on until
// another is closer by the Lyapunov cost of a `branch_hysteresis` position error along the
// axis P weighs least (options.hysteresis_cost is raised to it when lower).
ProjectorOptions with_branch_hysteresis(const ProjectorOptions& options, Real branch_hysteresis,
                                        const LyapunovMetric& metric) noexcept;

// One flight's reference time: the rules and the state they advance. What it reads of the
// maneuver (the metric, the arc-length table) belongs to the shared ManeuverModel.
class ReferenceTime {
 public:
  ReferenceTime(const std::shared_ptr<const ManeuverModel>& model, const ReferenceTimeRules& rules);
  // Builds its own arc-length table and copies the metric.
  [[deprecated("share a ManeuverModel: ReferenceTime(model, rules)")]] ReferenceTime(
      const Trajectory& trajectory, const ReferenceTimeRules& rules, const LyapunovMetric& metric);

  // Restarts at t_start: the clock starts there, the projection searches globally next.
  void reset(Real t_start) noexcept;
  // The start-up's global projection of z, ahead of the first step (at arming, outside the
  // control loop): the first step then starts warm from its answer. After reset(); for the
  // laws that project. Returns the projection's status.
  ProjectionStatus seed(const Projector& projector, const Vec7& z) noexcept;
  // Changing the law re-initializes it on the next step (a global projection, the clock).
  void set_source(TimeSource source) noexcept;
  TimeSource source() const noexcept { return rules_.source; }

  // The reference time at t for the measured z (integrator state eta), with ref = z_d(tau)
  // (a finite maneuver's end at rest once past it; Trajectory::evaluate_law: up to the
  // acceleration and the yaw rate, jerk, snap and yaw acceleration zero) and projection (pi(z)
  // where a law uses it; else tau and the cost there). Sets the progress bits of `status`.
  // Allocation-free. t and z must be finite (the controller checks them).
  Real next(const Projector& projector, Real t, const Vec7& z, const Vec3& eta, FlatOutput& ref,
            ProjectionResult& projection, Status& status) noexcept;

  Real tau() const noexcept { return tau_prev_; }  // the last tau given (0 after reset)
  Real rate() const noexcept;                      // d tau / dt of the last step
  bool arrived() const noexcept { return arrived_; }
  // Path length of a finite maneuver from tau to its end (0 for a periodic one), m.
  Real remaining_length(Real tau) const noexcept;
  const ReferenceTimeRules& rules() const noexcept { return rules_; }

  // The state a step changes, so that a step whose output is refused can be undone.
  struct Progress {
    Real t_start, t_prev, tau_prev, tau_projected, tau_reached, rate, step_dt, step_dtau;
    FlatOutput prev_ref;
    bool arrived, warm, seeded;
  };
  Progress progress() const noexcept {
    return {t_start_, t_prev_,    tau_prev_, tau_projected_, tau_reached_, rate_,
            step_dt_, step_dtau_, prev_ref_, arrived_,       warm_,        seeded_};
  }
  void restore(const Progress& p) noexcept {
    t_start_ = p.t_start, t_prev_ = p.t_prev, tau_prev_ = p.tau_prev;
    tau_projected_ = p.tau_projected;
    tau_reached_ = p.tau_reached, rate_ = p.rate, step_dt_ = p.step_dt, step_dtau_ = p.step_dtau;
    prev_ref_ = p.prev_ref, arrived_ = p.arrived, warm_ = p.warm, seeded_ = p.seeded;
  }

 private:
  // pi(z): warm from tau_projected_ (global at start-up), held after the rewind floor.
  void project(const Projector& projector, Real t, const Vec7& z, const Vec3& eta,
               ProjectionResult& projection, Status& status) noexcept;
  // d tau / dt of time_stretch (from the last reference, as PX4) and of update_law (at tau).
  Real stretch_rate(const Vec7& z) const noexcept;
  Real update_rate(const Trajectory& trajectory, const Vec7& z, const Vec3& eta, Real tau) noexcept;

  ReferenceTimeRules rules_;
  std::shared_ptr<const LyapunovMetric> metric_;  // P_z, P_eta_z, integral_shift
  std::shared_ptr<const ArcLengthTable> path_;    // arrival, remaining_length
  Real duration_ = 0.0;  // T, and whether periodic: read every step, kept here
  bool periodic_ = false;

  Real t_start_ = 0.0;
  Real t_prev_ = 0.0;
  Real tau_prev_ = 0.0;
  // Where the next projection starts warm: pi's last answer, or tau where the rest rule moved
  // it on through a rest (the cost is flat there). Not tau after arrival or under the
  // leash: tau leads pi by more than the warm window there.
  Real tau_projected_ = 0.0;
  Real tau_reached_ = 0.0;  // the furthest tau pi gave so far (max_rewind)
  Real rate_ = 1.0;         // time_stretch, update_law: the law's d tau / dt
  Real step_dt_ = 0.0;      // the other laws: the last step's dt and d tau
  Real step_dtau_ = 0.0;
  FlatOutput prev_ref_{};   // z_d(tau_prev_): time_stretch reads the last reference
  FlatOutput predicted_{};  // update_law's workspace
  bool arrived_ = false;    // arrival_radius reached: tau keeps up with the clock
  bool warm_ = false;       // tau_prev_, t_prev_, prev_ref_ valid
  bool seeded_ = false;     // tau_projected_ holds seed()'s answer: the first step is warm
};

}  // namespace MANREG_ABI
}  // namespace manreg
