// Physical parameters of a vectored-thrust vehicle, Crazyflie 2.x by default.
#pragma once

#include "manreg/types.hpp"

namespace manreg {

struct VehicleParams {
  double mass = 0.029;  // kg, crazyflie-firmware platform_defaults_cf2.h
  // Principal inertia, kg m^2 (Foerster 2015, as used by firmware controller_lee).
  Vec3 inertia{16.571710e-6, 16.655602e-6, 29.261652e-6};
  double gravity = 9.81;               // m/s^2, the firmware's value
  double arm_length = 0.046;           // m, motor to centre
  double thrust_to_torque = 0.006993;  // m, yaw torque per newton of motor thrust
  double motor_thrust_min = 0.0128;    // N per motor (idle)
  double motor_thrust_max = 0.12;      // N per motor
  double max_tilt = 0.5235987755982988;  // rad (30 deg): command limit on the tilt of the thrust axis

  double thrust_min() const noexcept { return 4.0 * motor_thrust_min; }
  double thrust_max() const noexcept { return 4.0 * motor_thrust_max; }
  double hover_thrust() const noexcept { return mass * gravity; }

  // Throws std::invalid_argument naming the offending field and value.
  void validate() const;

  static VehicleParams crazyflie() { return VehicleParams{}; }
};

}  // namespace manreg
