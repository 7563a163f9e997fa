// Feedback linearization of the reduced model (paper Section III):
// virtual input mu = [mu_p; mu_psi] -> command u = [thrust; roll; pitch; yaw_rate].
#pragma once

#include "manreg/real.hpp"
#include "manreg/status.hpp"
#include "manreg/types.hpp"
#include "manreg/vehicle.hpp"

namespace manreg {
inline namespace MANREG_ABI {

struct AttitudeCommand {
  Real thrust = 0.0;    // N
  Real roll = 0.0;      // rad
  Real pitch = 0.0;     // rad
  Real yaw_rate = 0.0;  // rad/s (psi')

  Vec4 as_vector() const noexcept { return {thrust, roll, pitch, yaw_rate}; }
};

// A vehicle's command limits in the form feedback_linearize uses, computed once: a
// control loop keeps one beside its vehicle (no tangent of the tilt limit per step).
struct CommandLimits {
  CommandLimits() = default;
  explicit CommandLimits(const VehicleParams& vehicle) noexcept;
  Real mass = 0.0;                // kg
  Real gravity = 0.0;             // m/s^2
  Real specific_force_min = 0.0;  // thrust_min / mass, m/s^2
  Real specific_force_max = 0.0;  // thrust_max / mass, m/s^2
  Real tan_max_tilt = 0.0;        // tan(max_tilt)
};

// Writes the command that gives p'' = mu_p and psi' = mu_psi on the reduced model.
// Limits, in this order: vertical (thrust >= thrust_min even at zero tilt, so a free
// fall mu3 >= g is clipped), tilt (horizontal mu scaled to vehicle.max_tilt),
// total thrust (clipped to [thrust_min, thrust_max], direction kept).
// `mu_applied` (optional) receives the mu the command actually achieves.
// Non-finite input writes a level hover command and returns Status::invalid_input.
Status feedback_linearize(const VehicleParams& vehicle, Real yaw, const Vec4& mu,
                          AttitudeCommand& out, Vec4* mu_applied = nullptr) noexcept;
Status feedback_linearize(const CommandLimits& limits, Real yaw, const Vec4& mu,
                          AttitudeCommand& out, Vec4* mu_applied = nullptr) noexcept;

// The exact map without limits (differential flatness of a reference): needs mu3 < g;
// otherwise it writes the thrust_min level command and returns thrust_saturated_low.
Status feedback_linearize_exact(const VehicleParams& vehicle, Real yaw, const Vec4& mu,
                                AttitudeCommand& out) noexcept;

// The inverse map: the mu that command u achieves at yaw psi (exact, no limits).
Vec4 achieved_virtual_input(const VehicleParams& vehicle, Real yaw,
                            const AttitudeCommand& u) noexcept;

}  // namespace MANREG_ABI
}  // namespace manreg
