// The Crazyflie X-configuration mixer: total thrust and body torques <-> four motor forces,
// with per-motor limits.
//
// Body frame FRD (x forward, y right, z down), torques about the body axes. Motors as on
// the Crazyflie 2.x, each at arm_length from the centre on the diagonals:
//   M1 front-right (+d, +d), M2 back-right (-d, +d), M3 back-left (-d, -d),
//   M4 front-left (+d, -d),  d = arm_length / sqrt(2).
// M1 and M3 spin counter-clockwise seen from above, M2 and M4 clockwise; a motor's
// reaction torque about body z is +-thrust_to_torque * force. Then, with c = thrust_to_torque,
//   thrust = f1 + f2 + f3 + f4
//   tau_x  = d (-f1 - f2 + f3 + f4)      (right side up is +roll)
//   tau_y  = d ( f1 - f2 - f3 + f4)      (nose up is +pitch)
//   tau_z  = c ( f1 - f2 + f3 - f4)
// which is crazyflie-firmware's power_distribution_quadrotor.c rewritten from its FLU body
// frame into FRD (tau_y and tau_z change sign).
#pragma once

#include <cstdint>

#include "manreg/types.hpp"
#include "manreg/vehicle.hpp"

namespace manreg {

// What the clipping had to give up, as flags.
enum class MixerStatus : std::uint8_t {
  ok = 0,
  roll_pitch_scaled = 1u << 0,  // roll/pitch torque too large for the motor range: scaled down
  yaw_reduced = 1u << 1,        // yaw torque reduced to fit beside roll/pitch
  thrust_lowered = 1u << 2,     // total thrust lowered to keep the torques (upper limit)
  thrust_raised = 1u << 3,      // total thrust raised to keep the torques (idle limit)
  invalid_input = 1u << 4,      // non-finite thrust or torque: all motors at idle
};

constexpr MixerStatus operator|(MixerStatus a, MixerStatus b) noexcept {
  return static_cast<MixerStatus>(static_cast<std::uint8_t>(a) | static_cast<std::uint8_t>(b));
}
inline MixerStatus& operator|=(MixerStatus& a, MixerStatus b) noexcept { return a = a | b; }
constexpr bool has(MixerStatus s, MixerStatus flag) noexcept {
  return (static_cast<std::uint8_t>(s) & static_cast<std::uint8_t>(flag)) != 0;
}

struct MixerOutput {
  Vec4 forces = Vec4::Zero();  // N per motor, M1..M4, within [motor_thrust_min, motor_thrust_max]
  Vec4 wrench = Vec4::Zero();  // what the forces give: [thrust; tau_x; tau_y; tau_z]
  MixerStatus status = MixerStatus::ok;
  bool saturated() const noexcept { return status != MixerStatus::ok; }
};

class Mixer {
 public:
  // Throws std::invalid_argument for a bad vehicle (see VehicleParams::validate).
  explicit Mixer(const VehicleParams& vehicle);

  // [thrust; tau_x; tau_y; tau_z] from the four motor forces (exact, no limits).
  Vec4 wrench_from_forces(const Vec4& forces) const noexcept;
  // The exact inverse, without limits.
  Vec4 forces_from_wrench(const Vec4& wrench) const noexcept;

  // Forces within the per-motor limits, giving up, in this order of priority:
  //  1. roll/pitch torque is kept if the motor range can hold it, else scaled down along its
  //     own direction (attitude stability first, as every multirotor mixer does);
  //  2. yaw torque is kept if it fits beside roll/pitch, else reduced (the weakest axis and
  //     the least urgent one);
  //  3. total thrust is moved, as little as possible, into the range left by the torques:
  //     lowered at the top (the firmware's powerDistributionCap does this) and raised at
  //     idle (rather than clipping single motors there, which would lose the torque).
  // The result is exact: out.wrench is the wrench of out.forces. Non-finite input gives all
  // motors at idle and MixerStatus::invalid_input.
  MixerStatus mix(double thrust, const Vec3& torque, MixerOutput& out) const noexcept;
  // mix() without out.wrench (left as it was): for a caller that needs the forces alone.
  MixerStatus mix_forces(double thrust, const Vec3& torque, MixerOutput& out) const noexcept;

  const VehicleParams& vehicle() const noexcept { return vehicle_; }
  double diagonal() const noexcept { return d_; }

 private:
  template <bool kWrench>
  MixerStatus mix_impl(double thrust, const Vec3& torque, MixerOutput& out) const noexcept;

  VehicleParams vehicle_;
  double d_ = 0.0;                                      // arm_length / sqrt(2)
  double c_ = 0.0;                                      // thrust_to_torque
  double quarter_over_d_ = 0.0, quarter_over_c_ = 0.0;  // 0.25 / d_, 0.25 / c_: mix multiplies
};

}  // namespace manreg
