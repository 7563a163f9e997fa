#include "manreg/feedback_linearization.hpp"

#include "manreg/model.hpp"

#include <algorithm>
#include <cmath>
#include "manreg/real.hpp"

namespace manreg {
inline namespace MANREG_ABI {

namespace {

// m/s^2. Below it the tilt of the specific force is not computed (a level command instead):
// 1e-9 g, far below what a motor resolves, well above where fx / fz could overflow.
constexpr Real kMinSpecificForce = 1e-8;

// Paper eqs. 8-10: theta first, then phi from c(theta).
void angles_from_specific_force(Real yaw, Real fx, Real fy, Real fz,
                                AttitudeCommand& out) noexcept {
  // [u1~; u2~] = Q(psi)^T mu_xy / (mu3 - g) with mu_xy = -[fx; fy], mu3 - g = -fz.
  const Real s = std::sin(yaw), c = std::cos(yaw);
  const Real u1 = (s * fx - c * fy) / fz;
  const Real u2 = (c * fx + s * fy) / fz;
  out.pitch = std::atan(u2);
  out.roll = std::atan(u1 / std::sqrt(1.0 + u2 * u2));  // cos(atan(u2)) u1
}

}  // namespace

CommandLimits::CommandLimits(const VehicleParams& vehicle) noexcept
    : mass(vehicle.mass),
      gravity(vehicle.gravity),
      specific_force_min(vehicle.thrust_min() / vehicle.mass),
      specific_force_max(vehicle.thrust_max() / vehicle.mass),
      tan_max_tilt(std::tan(vehicle.max_tilt)) {}

Status feedback_linearize(const VehicleParams& vehicle, Real yaw, const Vec4& mu,
                          AttitudeCommand& out, Vec4* mu_applied) noexcept {
  return feedback_linearize(CommandLimits(vehicle), yaw, mu, out, mu_applied);
}

Status feedback_linearize(const CommandLimits& limits, Real yaw, const Vec4& mu,
                          AttitudeCommand& out, Vec4* mu_applied) noexcept {
  if (!std::isfinite(yaw) || !mu.allFinite()) {
    out = AttitudeCommand{limits.mass * limits.gravity, 0.0, 0.0, 0.0};
    if (mu_applied) mu_applied->setZero();
    return Status::invalid_input;
  }
  Status status = Status::ok;
  const Real g = limits.gravity;
  // Specific thrust force F = g e3 - mu_p = (f / m) R e3; F_z = c(phi) c(theta) f / m.
  Real fx = -mu[0], fy = -mu[1], fz = g - mu[2];
  if (fz < limits.specific_force_min) {  // includes free fall and upward acceleration beyond g
    fz = limits.specific_force_min;
    status |= Status::thrust_saturated_low;
  }
  // No upward thrust at all (thrust_min = 0 and a free fall or more asked for): the thrust
  // direction is free, so the command is level at zero thrust (the tilt of a zero force is
  // 0 / 0). The same for a positive fz too small to divide by.
  if (!(fz >= kMinSpecificForce)) {
    out = AttitudeCommand{limits.mass * std::max<Real>(fz, 0.0), 0.0, 0.0, mu[3]};
    if (fx != 0.0 || fy != 0.0) status |= Status::tilt_saturated;
    if (mu_applied) *mu_applied << 0.0, 0.0, g - std::max<Real>(fz, 0.0), mu[3];
    return status | Status::thrust_saturated_low;
  }
  // An overflow to inf (|mu| beyond 1e154) scales the horizontal part to zero, never NaN.
  const Real horizontal = std::sqrt(fx * fx + fy * fy);
  const Real horizontal_max = fz * limits.tan_max_tilt;
  Real ratio = horizontal / fz;  // tan of the tilt, <= tan_max_tilt after the clip
  if (horizontal > horizontal_max) {
    const Real k = horizontal_max / horizontal;
    fx *= k;
    fy *= k;
    ratio = limits.tan_max_tilt;
    status |= Status::tilt_saturated;
  }
  Real norm = fz * std::sqrt(1.0 + ratio * ratio);  // no overflow for a huge fz
  const Real norm_max = limits.specific_force_max;
  if (norm > norm_max) {  // keep the direction, give up magnitude
    const Real k = norm_max / norm;
    fx *= k;
    fy *= k;
    fz *= k;
    norm = norm_max;
    status |= Status::thrust_saturated_high;
  }
  out.thrust = limits.mass * norm;
  angles_from_specific_force(yaw, fx, fy, fz, out);
  out.yaw_rate = mu[3];
  if (mu_applied) *mu_applied << -fx, -fy, g - fz, mu[3];
  return status;
}

Status feedback_linearize_exact(const VehicleParams& vehicle, Real yaw, const Vec4& mu,
                                AttitudeCommand& out) noexcept {
  if (!std::isfinite(yaw) || !mu.allFinite()) {
    out = AttitudeCommand{vehicle.hover_thrust(), 0.0, 0.0, 0.0};
    return Status::invalid_input;
  }
  const Real fx = -mu[0], fy = -mu[1], fz = vehicle.gravity - mu[2];
  if (!(fz > 0.0)) {
    out = AttitudeCommand{vehicle.thrust_min(), 0.0, 0.0, mu[3]};
    return Status::thrust_saturated_low;
  }
  out.thrust = vehicle.mass * std::sqrt(fx * fx + fy * fy + fz * fz);
  angles_from_specific_force(yaw, fx, fy, fz, out);
  out.yaw_rate = mu[3];
  return Status::ok;
}

Vec4 achieved_virtual_input(const VehicleParams& vehicle, Real yaw,
                            const AttitudeCommand& u) noexcept {
  Vec4 mu;
  mu.head<3>() = vehicle.gravity * Vec3::UnitZ() -
                 (u.thrust / vehicle.mass) * body_z_axis(u.roll, u.pitch, yaw);
  mu[3] = u.yaw_rate;
  return mu;
}

}  // namespace MANREG_ABI
}  // namespace manreg
