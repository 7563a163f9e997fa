// The vectored-thrust model (paper eqs. 1-4) and its reduced position form (eqs. 5-6, 9).
#pragma once

#include "manreg/real.hpp"
#include "manreg/types.hpp"
#include "manreg/vehicle.hpp"

namespace manreg {
inline namespace MANREG_ABI {

// R = Rz(yaw) Ry(pitch) Rx(roll): body to inertial (NED).
Mat3 rotation_from_rpy(Real roll, Real pitch, Real yaw) noexcept;
// Inverse of rotation_from_rpy for pitch in (-pi/2, pi/2); returns [roll, pitch, yaw].
Vec3 rpy_from_rotation(const Mat3& R) noexcept;
// R e3, the body z axis in NED (paper eq. 6). Thrust acts along -R e3.
Vec3 body_z_axis(Real roll, Real pitch, Real yaw) noexcept;
// The skew-symmetric matrix Omega with Omega b = w x b.
Mat3 hat(const Vec3& w) noexcept;

// Reduced model x = [p; v; psi], u = [f; roll; pitch; yaw_rate]:
// p' = v, v' = g e3 - (f/m) R e3, psi' = yaw_rate.
Vec7 reduced_dynamics(const VehicleParams& vehicle, const Vec7& x, const Vec4& u) noexcept;

// Full rigid body (p, v, R, omega), omega in the body frame.
struct RigidBodyState {
  Vec3 p = Vec3::Zero();
  Vec3 v = Vec3::Zero();
  Mat3 R = Mat3::Identity();
  Vec3 omega = Vec3::Zero();
};

struct RigidBodyDerivative {
  Vec3 p_dot;
  Vec3 v_dot;
  Mat3 R_dot;
  Vec3 omega_dot;
};

// p' = v, v' = g e3 - (f/m) R e3 + force/m, R' = R hat(omega),
// omega' = I^-1 (-omega x I omega + torque). `force` is an external force in NED.
void rigid_body_dynamics(const VehicleParams& vehicle, const RigidBodyState& x, Real thrust,
                         const Vec3& torque, const Vec3& external_force,
                         RigidBodyDerivative& out) noexcept;

// z = [p; v; yaw] of a rigid-body state.
Vec7 linear_state(const RigidBodyState& x) noexcept;

}  // namespace MANREG_ABI
}  // namespace manreg
