// Status flags returned by the real-time calls. Several can be set at once.
#pragma once

#include <cstdint>
#include "manreg/real.hpp"

namespace manreg {
inline namespace MANREG_ABI {

enum class Status : std::uint32_t {
  ok = 0,
  thrust_saturated_high = 1u << 0,  // commanded thrust above the limit, clipped
  thrust_saturated_low = 1u << 1,   // below the minimum, or a free fall (mu3 - g >= 0) asked for
  tilt_saturated = 1u << 2,         // horizontal acceleration clipped to the tilt limit
  invalid_input = 1u << 3,          // non-finite state or time: a safe hover command was written
  projection_clamped = 1u << 4,     // tau at an end of a finite maneuver
  projection_degenerate = 1u << 5,  // z_d' = 0 or equidistant: tau is valid but not unique
  projection_fallback = 1u << 6,    // warm projection failed, the global search was used
  projection_not_converged = 1u << 7,
  integrator_saturated = 1u << 8,
  reference_at_rest = 1u << 9,  // maneuver at rest at pi(z): tau advanced with the clock
  rewind_held = 1u << 10,       // pi(z) lay further back than max_rewind: tau kept after it
  arrived = 1u << 11,  // near the end of a finite maneuver (arrival_radius): tau with the clock
  // Faults from bit 16 on. The command is then the safe level hover (thrust = m g, roll =
  // pitch = yaw rate = 0) and the controller state is what it was before the step.
  non_finite_output = 1u << 16,  // the control law produced a non-finite value (overflow)
};

constexpr Status operator|(Status a, Status b) noexcept {
  return static_cast<Status>(static_cast<std::uint32_t>(a) | static_cast<std::uint32_t>(b));
}
constexpr Status operator&(Status a, Status b) noexcept {
  return static_cast<Status>(static_cast<std::uint32_t>(a) & static_cast<std::uint32_t>(b));
}
inline Status& operator|=(Status& a, Status b) noexcept { return a = a | b; }
constexpr bool any(Status s) noexcept { return static_cast<std::uint32_t>(s) != 0; }
constexpr bool has(Status s, Status flag) noexcept { return any(s & flag); }

// The statuses that say the output is not the control law's: the safe hover was written.
// Every other status comes with finite outputs (invariant of Controller::step).
constexpr Status kFailureStatus = Status::invalid_input | Status::non_finite_output;
constexpr bool failed(Status s) noexcept { return has(s, kFailureStatus); }

}  // namespace MANREG_ABI
}  // namespace manreg
