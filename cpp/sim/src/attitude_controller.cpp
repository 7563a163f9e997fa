#include "manreg/attitude_controller.hpp"
#include "clones.hpp"
#include "require.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

#include <Eigen/Geometry>  // cross

namespace manreg {

namespace {

using detail::require;

template <int N>
void require_each(const Eigen::Matrix<double, N, 1>& v, const char* name, bool strictly_positive) {
  for (int i = 0; i < N; ++i) {
    const double x = v[i];
    const bool ok = std::isfinite(x) && (strictly_positive ? x > 0.0 : x >= 0.0);
    require(ok, std::string("AttitudeGains.") + name + "[" + std::to_string(i) + "]", x,
            strictly_positive ? "must be positive and finite" : "must be finite and non-negative");
  }
}

template <int N>
Eigen::Matrix<double, N, 1> clamp_abs(const Eigen::Matrix<double, N, 1>& x,
                                      const Eigen::Matrix<double, N, 1>& limit) noexcept {
  return x.cwiseMax(-limit).cwiseMin(limit);
}

}  // namespace

void AttitudeGains::validate() const {
  require_each<2>(attitude_kp, "attitude_kp", true);
  require_each<2>(attitude_ki, "attitude_ki", false);
  require_each<2>(attitude_integral_limit, "attitude_integral_limit", false);
  require_each<3>(rate_kp, "rate_kp", true);
  require_each<3>(rate_ki, "rate_ki", false);
  require_each<3>(rate_kd, "rate_kd", false);
  require_each<3>(rate_integral_limit, "rate_integral_limit", false);
}

AttitudeController::AttitudeController(const VehicleParams& vehicle, const AttitudeGains& gains,
                                       double rate_hz)
    : vehicle_(vehicle), gains_(gains) {
  vehicle_.validate();
  gains_.validate();
  require(std::isfinite(rate_hz) && rate_hz > 0.0, "attitude_rate", rate_hz,
          "must be positive and finite");
  dt_ = 1.0 / rate_hz;
  rate_hz_ = rate_hz;
  for (int i = 0; i < 3; ++i) {
    // Rate loop on the sampled integrator omega_{k+1} = omega_k + T alpha_k with D on the
    // measurement: z^2 - (1 - T kp - kd) z - kd; Jury needs T kp + 2 kd < 2. Keep half.
    const double margin = dt_ * gains_.rate_kp[i] + 2.0 * gains_.rate_kd[i];
    require(margin <= 1.0, "AttitudeGains.rate_kp[" + std::to_string(i) + "]", gains_.rate_kp[i],
            "rate loop too fast for attitude_rate: needs rate_kp / attitude_rate + 2 rate_kd <= 1");
  }
  reset();
}

void AttitudeController::reset() noexcept {
  attitude_integral_.setZero();
  rate_integral_.setZero();
  omega_prev_.setZero();
  has_prev_ = false;
}

void AttitudeController::step(const Vec3& rpy, const Vec3& omega, const AttitudeCommand& command,
                              AttitudeOutput& out) noexcept {
  step_impl(rpy, nullptr, omega, command, out);
}

void AttitudeController::step(const Vec3& rpy, const Vec4& trig, const Vec3& omega,
                              const AttitudeCommand& command, AttitudeOutput& out) noexcept {
  step_impl(rpy, &trig, omega, command, out);
}

MANREG_AVX_CLONES void AttitudeController::step_impl(const Vec3& rpy, const Vec4* trig,
                                                     const Vec3& omega,
                                                     const AttitudeCommand& command,
                                                     AttitudeOutput& out) noexcept {
  const bool command_finite = std::isfinite(command.thrust) && std::isfinite(command.roll) &&
                              std::isfinite(command.pitch) && std::isfinite(command.yaw_rate);
  out.command_fault = !command_finite;
  if (!rpy.allFinite() || !omega.allFinite()) {
    out.thrust = std::isfinite(command.thrust) ? command.thrust : vehicle_.hover_thrust();
    out.torque.setZero();
    out.rate_setpoint.setZero();
    out.angular_acceleration.setZero();
    out.valid = false;
    return;
  }
  if (!command_finite) {
    step_impl(rpy, trig, omega, AttitudeCommand{vehicle_.hover_thrust(), 0.0, 0.0, 0.0}, out);
    out.command_fault = true;
    return;
  }

  // Angle loop: roll and pitch.
  const Vec2 angle_error{wrap_angle(command.roll - rpy[0]), wrap_angle(command.pitch - rpy[1])};
  attitude_integral_ =
      clamp_abs<2>(attitude_integral_ + dt_ * angle_error, gains_.attitude_integral_limit);
  const Vec2 angle_rates = gains_.attitude_kp.cwiseProduct(angle_error) +
                           gains_.attitude_ki.cwiseProduct(attitude_integral_);

  // Euler rates -> body rates (R = Rz Ry Rx): the yaw rate command is psi', not omega_z.
  double sr, cr, sp, cp;
  if (trig) {
    sr = (*trig)[0], cr = (*trig)[1], sp = (*trig)[2], cp = (*trig)[3];
  } else {
    sr = std::sin(rpy[0]), cr = std::cos(rpy[0]);
    sp = std::sin(rpy[1]), cp = std::cos(rpy[1]);
  }
  const double roll_rate = angle_rates[0], pitch_rate = angle_rates[1];
  const double yaw_rate = command.yaw_rate;
  out.rate_setpoint = {roll_rate - sp * yaw_rate, cr * pitch_rate + sr * cp * yaw_rate,
                       -sr * pitch_rate + cr * cp * yaw_rate};

  // Rate loop.
  const Vec3 rate_error = out.rate_setpoint - omega;
  rate_integral_ = clamp_abs<3>(rate_integral_ + dt_ * rate_error, gains_.rate_integral_limit);
  const Vec3 omega_rate = has_prev_ ? Vec3(rate_hz_ * (omega - omega_prev_)) : Vec3::Zero();
  omega_prev_ = omega;
  has_prev_ = true;
  out.angular_acceleration = gains_.rate_kp.cwiseProduct(rate_error) +
                             gains_.rate_ki.cwiseProduct(rate_integral_) -
                             gains_.rate_kd.cwiseProduct(omega_rate);

  const Vec3& I = vehicle_.inertia;
  out.torque = I.cwiseProduct(out.angular_acceleration) + omega.cross(I.cwiseProduct(omega));
  out.thrust = command.thrust;
  out.valid = true;
}

}  // namespace manreg
