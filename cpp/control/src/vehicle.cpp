#include "manreg/vehicle.hpp"
#include "require.hpp"

#include <cmath>
#include "manreg/real.hpp"

namespace manreg {
inline namespace MANREG_ABI {

namespace {
bool positive(Real x) { return std::isfinite(x) && x > 0.0; }
}  // namespace

void VehicleParams::validate() const { detail::raise_if(check()); }

ConfigError VehicleParams::check() const noexcept {
  detail::Checker c("VehicleParams.");
  auto require = [&c](bool ok, const char* field, Real value, const char* what) {
    c.require(ok, field, value, what);
  };
  require(positive(mass), "mass", mass, "must be positive and finite");
  for (int i = 0; i < 3; ++i) {
    const char* names[] = {"inertia[0]", "inertia[1]", "inertia[2]"};
    require(positive(inertia[i]), names[i], inertia[i], "must be positive and finite");
  }
  // Principal moments of a rigid body satisfy the triangle inequality.
  require(inertia[0] + inertia[1] >= inertia[2] && inertia[1] + inertia[2] >= inertia[0] &&
              inertia[0] + inertia[2] >= inertia[1],
          "inertia[2]", inertia[2], "principal moments must satisfy the triangle inequality");
  require(positive(gravity), "gravity", gravity, "must be positive and finite");
  require(positive(arm_length), "arm_length", arm_length, "must be positive and finite");
  require(positive(thrust_to_torque), "thrust_to_torque", thrust_to_torque,
          "must be positive and finite");
  require(std::isfinite(motor_thrust_min) && motor_thrust_min >= 0.0, "motor_thrust_min",
          motor_thrust_min, "must be finite and non-negative");
  require(std::isfinite(motor_thrust_max) && motor_thrust_max > motor_thrust_min,
          "motor_thrust_max", motor_thrust_max, "must be finite and above motor_thrust_min");
  require(thrust_max() > hover_thrust(), "motor_thrust_max", motor_thrust_max,
          "four motors cannot lift mass * gravity");
  require(thrust_min() < hover_thrust(), "motor_thrust_min", motor_thrust_min,
          "four idle motors already lift more than mass * gravity");
  require(std::isfinite(max_tilt) && max_tilt > 0.0 && max_tilt < 0.5 * kPi, "max_tilt", max_tilt,
          "must be in (0, pi/2) rad");
  for (int i = 0; i < 3; ++i) {
    const char* names[] = {"rotor_drag[0]", "rotor_drag[1]", "rotor_drag[2]"};
    require(std::isfinite(rotor_drag[i]) && rotor_drag[i] >= 0.0, names[i], rotor_drag[i],
            "must be finite and >= 0");
  }
  require(positive(thrust_coefficient), "thrust_coefficient", thrust_coefficient,
          "must be positive and finite");
  return c.result();
}

}  // namespace MANREG_ABI
}  // namespace manreg
