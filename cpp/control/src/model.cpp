#include "manreg/model.hpp"

#include <algorithm>
#include "manreg/real.hpp"

namespace manreg {
inline namespace MANREG_ABI {

Mat3 rotation_from_rpy(Real roll, Real pitch, Real yaw) noexcept {
  const Real cr = std::cos(roll), sr = std::sin(roll);
  const Real cp = std::cos(pitch), sp = std::sin(pitch);
  const Real cy = std::cos(yaw), sy = std::sin(yaw);
  Mat3 R;
  R << cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr,  //
      sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr,   //
      -sp, cp * sr, cp * cr;
  return R;
}

Vec3 rpy_from_rotation(const Mat3& R) noexcept {
  const Real sp = std::clamp<Real>(-R(2, 0), -1.0, 1.0);
  return {std::atan2(R(2, 1), R(2, 2)), std::asin(sp), std::atan2(R(1, 0), R(0, 0))};
}

Vec3 body_z_axis(Real roll, Real pitch, Real yaw) noexcept {
  const Real cr = std::cos(roll), sr = std::sin(roll);
  const Real cp = std::cos(pitch), sp = std::sin(pitch);
  const Real cy = std::cos(yaw), sy = std::sin(yaw);
  return {sr * sy + cy * sp * cr, -sr * cy + sy * sp * cr, cr * cp};
}

Mat3 hat(const Vec3& w) noexcept {
  Mat3 S;
  S << 0.0, -w.z(), w.y(),  //
      w.z(), 0.0, -w.x(),   //
      -w.y(), w.x(), 0.0;
  return S;
}

Vec7 reduced_dynamics(const VehicleParams& vehicle, const Vec7& x, const Vec4& u) noexcept {
  Vec7 dx;
  dx.segment<3>(zi::p) = x.segment<3>(zi::v);
  dx.segment<3>(zi::v) =
      vehicle.gravity * Vec3::UnitZ() - (u[0] / vehicle.mass) * body_z_axis(u[1], u[2], x[zi::psi]);
  dx[zi::psi] = u[3];
  return dx;
}

void rigid_body_dynamics(const VehicleParams& vehicle, const RigidBodyState& x, Real thrust,
                         const Vec3& torque, const Vec3& external_force,
                         RigidBodyDerivative& out) noexcept {
  const Vec3& I = vehicle.inertia;
  out.p_dot = x.v;
  out.v_dot = vehicle.gravity * Vec3::UnitZ() - (thrust / vehicle.mass) * x.R.col(2) +
              external_force / vehicle.mass;
  out.R_dot = x.R * hat(x.omega);
  const Vec3 Iw = I.cwiseProduct(x.omega);
  out.omega_dot = (torque - x.omega.cross(Iw)).cwiseQuotient(I);
}

Vec7 linear_state(const RigidBodyState& x) noexcept {
  Vec7 z;
  z << x.p, x.v, std::atan2(x.R(1, 0), x.R(0, 0));
  return z;
}

}  // namespace MANREG_ABI
}  // namespace manreg
