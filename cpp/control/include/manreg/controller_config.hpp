// The configuration of a Controller: its vehicle, gains, time source and the rules of
// each part of the law, validated once at construction (ManeuverModel).
#pragma once

#include <cstdint>

#include "manreg/gains.hpp"
#include "manreg/projection.hpp"
#include "manreg/real.hpp"
#include "manreg/reference_time.hpp"
#include "manreg/vehicle.hpp"

namespace manreg {
inline namespace MANREG_ABI {

// How the law rejects steady disturbances (docs/disturbance-rejection.md). The feedforward
// terms enter as mu_p -= f; their part along the path (the reference velocity at tau) is
// bounded by along_path_limit, so that a hand holding the vehicle back outpushes it.
enum class DisturbanceRejection : std::uint8_t {
  paper,                    // eqs. 13-14 as printed, integrator eta always on (clamped)
  conditional_integration,  // paper + eta integrates only near the path and unsaturated
  split_integrator,         // + along-path integral of the speed error, bounded
  observer,                 // + disturbance observer on p'' = mu + d, along-path part bounded;
                            //   it replaces eta (kept 0, so pi projects z itself)
};

struct ControllerConfig {
  VehicleParams vehicle{};
  Gains gains{};
  TimeSource time_source = TimeSource::projection;
  ProjectorOptions projector{};
  // m s, per-axis bound on eta (anti-windup); the firmware's i_range_xy, i_range_z.
  Vec3 integral_limit{2.0, 2.0, 0.4};
  // With integral action, project z + S eta (the exact minimizer of the full cost with
  // the integrator, see LyapunovMetric) instead of z.
  bool project_with_integral = true;
  // N, limit on the commanded total thrust; 0 = the vehicle's (4 motor_thrust_max).
  Real max_thrust = 0.0;
  // m/s. Where the maneuver is at rest (||v_d(pi(z))|| below it: a rest-to-rest start or
  // end) pi is degenerate and cannot make progress; there tau = max(pi(z), tau_prev + dt),
  // so the maneuver starts and finishes. 0 disables.
  Real rest_speed = 0.02;
  // m. Maneuver regulation keeps the part of the curve it is on until another part is closer
  // by the Lyapunov cost of this position error (sets projector.hysteresis_cost when larger).
  // Without it a vehicle at the start of a maneuver that ends at rest where it started is as
  // close to the end and never sets off. 0 = the exact argmin.
  Real branch_hysteresis = 0.05;
  // s. On a finite maneuver tau never falls more than this behind the furthest tau pi(z)
  // has given (pi(z) is searched after that point instead): a maneuver whose end comes back near
  // its start, at the same speed (a figure8 that starts and ends at rest, flown with a lag), is
  // flown once rather than again from the start. Shorter returns (a vehicle pushed back along the
  // path) are pi's own answer. inf = pi over the whole curve, as in the paper.
  Real max_rewind = 1.0;
  // m. On a finite maneuver, once the vehicle is within this of the end point and pi(z) has
  // less than this of path left, the maneuver has arrived: from then on tau never falls
  // behind the clock, as at a rest point, and the reference runs its last centimetres to the
  // end (reset() starts again). Without it a vehicle that a steady wind holds a few
  // centimetres short of a rest end (where the maneuver is too slow to out-push it) never
  // finishes. 0 = never.
  Real arrival_radius = 0.05;
  // The time laws of flight stacks (docs/time-laws.md), same inner law and gains.
  // time_stretch (PX4): m, the horizontal and vertical position errors at which tau stops
  // (MPC_XY_ERR_MAX, MPC_Z_ERR_MAX defaults); 0 disables that axis group.
  Real stretch_xy_error_max = 2.0;
  Real stretch_z_error_max = 1.0;
  // leash: s, how far tau may run ahead of pi(z).
  Real leash_time = 0.5;
  // update_law: tau' = 1 - update_gain dV/dtau, clamped to [0, update_rate_max].
  Real update_gain = 10.0;
  Real update_rate_max = 2.0;
  DisturbanceRejection disturbance_rejection = DisturbanceRejection::observer;
  // rad/s, bandwidth L of the observer: d_hat' = L (d - d_hat) on p'' = mu_applied + d.
  Real observer_bandwidth = 4.0;
  // m/s^2, bound on the along-path part of the feedforward (observer, split_integrator): on
  // the 29 g Crazyflie 0.75 m/s^2 is 22 mN, a hand's push is ~1 N.
  Real along_path_limit = 0.75;
  // m/s^2, per-axis bound on the observer's estimate (anti-windup): horizontally 44 mN on the
  // Crazyflie (its rotor drag at 6 m/s of air), vertically 30 % of its weight.
  Vec3 feedforward_limit{1.5, 1.5, 3.0};
  // m. Except with `paper`, the integrators (eta, the observer, the along-path integral)
  // integrate only while ||p - p_d(tau)|| is within it and the command is not saturated
  // (conditional integration). inf = no band.
  Real integration_band = 0.1;
  // Samples of the arc-length table of a finite maneuver (the arrival rule and
  // remaining_length interpolate it): in [2, 10000000]. ManeuverModel::plan_memory sizes it
  // with the projection table from a memory budget.
  int arc_length_samples = 1024;

  ReferenceTimeRules reference_time_rules() const noexcept;
  void validate() const;               // throws std::invalid_argument naming the bad value
  ConfigError check() const noexcept;  // the same check as a value (the first bad one)
};

}  // namespace MANREG_ABI
}  // namespace manreg
