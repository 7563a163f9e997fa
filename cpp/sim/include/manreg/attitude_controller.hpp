// The onboard attitude loop: cascaded angle PI -> rate PID, in the style of the
// crazyflie-firmware PID attitude controller, with SI gains and an inertia model so that
// the rate loop asks for an angular acceleration and gets it:
//   angle loop (roll, pitch):  euler_rate_sp = kp e + ki int e,  e = wrap(cmd - angle)
//   yaw:                        euler_rate_sp_z = the commanded yaw rate psi'
//   body rates:                 omega_sp = W(roll, pitch) euler_rate_sp   (exact Euler kinematics)
//   rate loop (x, y, z):        alpha = kp e_w + ki int e_w - kd d omega/dt,  e_w = omega_sp -
//   omega torque:                     tau = I alpha + omega x I omega
#pragma once

#include "manreg/feedback_linearization.hpp"
#include "manreg/types.hpp"
#include "manreg/vehicle.hpp"

namespace manreg {

// Defaults and why. The firmware's roll/pitch gains are attitude Kp 6, Ki 3 (deg/s per deg,
// so the same in rad: 1/s, 1/s^2) and rate Kp 250, Ki 500, Kd 2.5 in motor-command units
// per deg/s. Converted at hover (motor thrust ~ PWM^2, slope 2 F/PWM = 2.6e-6 N per unit,
// legacy mixer roll/2 per motor, d = 0.0325 m, Ixx = 1.66e-5 kg m^2): 0.0102 rad/s^2 per
// unit, so rate Kp ~ 146 1/s, Ki ~ 292 1/s^2, Kd ~ 1.5 (dimensionless). That Kd only works
// behind the firmware's derivative low-pass and motor lag; unfiltered at 500 Hz the rate loop
// needs T kp + 2 kd < 2 (Jury), and kd ~ 1.5 is past it. With kd = 0 the firmware's
// effective bandwidth kp / (1 + kd) ~ 60 rad/s is matched and exceeded by kp = 100 1/s:
// 16x the angle loop (6 1/s) for a clean cascade, discrete pole 1 - T kp = 0.8 at 500 Hz,
// still stable with a 30 ms motor lag. Ki / Kp = 2 as in the firmware. Yaw rate: firmware
// Kp 120, Ki 16.7 -> 17 1/s, 2.4 1/s^2 (yaw torque is c / d ~ 5x weaker per unit).
// Integral limits are the firmware's: 20 deg s (angle), 33.3 deg and 166.7 deg (rates).
struct AttitudeGains {
  Vec2 attitude_kp{6.0, 6.0};                                            // 1/s (roll, pitch)
  Vec2 attitude_ki{3.0, 3.0};                                            // 1/s^2
  Vec2 attitude_integral_limit{0.3490658503988659, 0.3490658503988659};  // rad s
  Vec3 rate_kp{100.0, 100.0, 17.0};                                      // 1/s
  Vec3 rate_ki{200.0, 200.0, 2.4};                                       // 1/s^2
  Vec3 rate_kd{0.0, 0.0, 0.0};  // dimensionless (rad/s^2 per rad/s^2)
  Vec3 rate_integral_limit{0.5811946409141118, 0.5811946409141118, 2.909488935525478};  // rad

  static AttitudeGains crazyflie() { return AttitudeGains{}; }
  // Throws std::invalid_argument naming the bad gain: kp > 0, ki, kd, limits >= 0, finite.
  void validate() const;
};

struct AttitudeOutput {
  double thrust = 0.0;                       // N, passed through from the command
  Vec3 torque = Vec3::Zero();                // N m, body frame
  Vec3 rate_setpoint = Vec3::Zero();         // rad/s, body frame
  Vec3 angular_acceleration = Vec3::Zero();  // rad/s^2 asked for
  bool valid = true;                         // false: non-finite measurement, zero torque written
  // The command was not finite: the loop flew the level hover command instead (a fault, never
  // hidden as zero torque).
  bool command_fault = false;
};

class AttitudeController {
 public:
  // `vehicle` supplies the inertia the controller believes in. Throws std::invalid_argument
  // for bad gains, a bad vehicle, a rate that is not positive, or a discretely unstable rate
  // loop (needs T kp + 2 kd <= 1 per axis, half of the Jury bound, T = 1 / rate_hz).
  AttitudeController(const VehicleParams& vehicle, const AttitudeGains& gains, double rate_hz);

  void reset() noexcept;

  // One loop at the fixed rate. `rpy` = measured [roll, pitch, yaw] (rad), `omega` = gyro
  // (rad/s, body). Allocation-free. A non-finite measurement writes zero torque and the
  // command's thrust (hover thrust if that is not finite either), valid = false, and leaves
  // the integrators untouched. A non-finite command (any field) is replaced by the level
  // hover command (m g, roll = pitch = yaw rate = 0), which the loop then flies, with
  // command_fault = true.
  void step(const Vec3& rpy, const Vec3& omega, const AttitudeCommand& command,
            AttitudeOutput& out) noexcept;
  // The same loop with the sines and cosines of rpy's roll and pitch given,
  // trig = [sin roll, cos roll, sin pitch, cos pitch] (a caller holding the rotation matrix
  // has them without sin and cos: the Simulator). Trusted to match rpy; not checked.
  void step(const Vec3& rpy, const Vec4& trig, const Vec3& omega, const AttitudeCommand& command,
            AttitudeOutput& out) noexcept;

  const AttitudeGains& gains() const noexcept { return gains_; }
  double period() const noexcept { return dt_; }
  const Vec2& attitude_integral() const noexcept { return attitude_integral_; }
  const Vec3& rate_integral() const noexcept { return rate_integral_; }

 private:
  // trig: as above, or null to compute it from rpy (only once rpy is known to be finite).
  void step_impl(const Vec3& rpy, const Vec4* trig, const Vec3& omega,
                 const AttitudeCommand& command, AttitudeOutput& out) noexcept;

  VehicleParams vehicle_;
  AttitudeGains gains_;
  double dt_ = 0.0;
  double rate_hz_ = 0.0;  // 1 / dt_: the derivative multiplies
  Vec2 attitude_integral_ = Vec2::Zero();
  Vec3 rate_integral_ = Vec3::Zero();
  Vec3 omega_prev_ = Vec3::Zero();
  bool has_prev_ = false;
};

}  // namespace manreg
