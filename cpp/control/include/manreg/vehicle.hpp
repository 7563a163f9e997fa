// Physical parameters of a vectored-thrust vehicle, Crazyflie 2.x by default.
#pragma once

#include "manreg/config_error.hpp"
#include "manreg/real.hpp"
#include "manreg/types.hpp"

namespace manreg {
inline namespace MANREG_ABI {

struct VehicleParams {
  Real mass = 0.029;  // kg, crazyflie-firmware platform_defaults_cf2.h
  // Principal inertia, kg m^2 (Foerster 2015, as used by firmware controller_lee).
  Vec3 inertia{16.571710e-6, 16.655602e-6, 29.261652e-6};
  Real gravity = 9.81;                 // m/s^2, the firmware's value
  Real arm_length = 0.046;             // m, motor to centre
  Real thrust_to_torque = 0.006993;    // m, yaw torque per newton of motor thrust
  Real motor_thrust_min = 0.0128;      // N per motor (idle)
  Real motor_thrust_max = 0.12;        // N per motor
  Real max_tilt = 0.5235987755982988;  // rad (30 deg): command limit on the tilt of the thrust axis
  // Rotor drag (the H force), for the simulator: each rotor at speed w_i exerts
  // -w_i diag(k_d, k_d, k_z) (body-frame air-relative velocity), so the vehicle feels
  // -R D R^T (v - v_air) with D = diag(rotor_drag) sum_i w_i, w_i = sqrt(f_i / thrust_coefficient).
  // Values: rotorpy's Crazyflie (vehicles/crazyflie_params.py: k_d 10.2506e-7, k_z 7.553e-7
  // kg/rad, k_eta 2.3e-8 N/(rad/s)^2), after Foerster 2015 (ETH, "System identification of the
  // Crazyflie 2.0"); the linear model is Kai et al. 2017 / Faessler et al. 2018 (RA-L).
  // At hover D_xy = 7.2e-3 N s/m.
  Vec3 rotor_drag{10.2506e-7, 10.2506e-7, 7.553e-7};  // kg/rad: [k_d, k_d, k_z], body x, y, z
  Real thrust_coefficient = 2.3e-8;                   // N/(rad/s)^2, f = k_eta w^2 per rotor

  Real thrust_min() const noexcept { return 4.0 * motor_thrust_min; }
  Real thrust_max() const noexcept { return 4.0 * motor_thrust_max; }
  Real hover_thrust() const noexcept { return mass * gravity; }

  // Throws std::invalid_argument naming the offending field and value.
  void validate() const;
  // The same check as a value: ok(), or the first bad field and its value.
  ConfigError check() const noexcept;

  static VehicleParams crazyflie() { return VehicleParams{}; }
};

}  // namespace MANREG_ABI
}  // namespace manreg
