// Internals shared by the trajectory sources (trajectory.cpp: checks and evaluation;
// trajectory_factories.cpp: analytic curves, turns, piecewise polynomials;
// trajectory_data.cpp: Crazyswarm files and sampled splines). Not installed.
#pragma once

#include <cmath>
#include <string>
#include <string_view>
#include <vector>

#include "manreg/real.hpp"
#include "manreg/trajectory.hpp"
#include "require.hpp"

namespace manreg {
inline namespace MANREG_ABI {
namespace trajectory_internal {

constexpr int kC = Trajectory::kCoefficients;
constexpr int kCh = Trajectory::kChannels;

// The trajectory checks (require.hpp) say "Trajectory::<where>: <what>", numbers in their
// shortest form (1e+200, not 9.9999999999999997e+199).
inline std::string num(Real x) { return detail::shortest(x); }

// "Trajectory::<where>: <parts...>" thrown (require.hpp's fail: a fixed buffer, no std::string).
template <class... Parts>
[[noreturn]] void fail_with(std::string_view where, const Parts&... parts) {
  detail::fail("Trajectory::", where, ": ", parts...);
}

[[noreturn]] inline void fail(std::string_view where, std::string_view what) {
  fail_with(where, what);
}

// The factories' argument checks; the failures out of line.
[[noreturn]] MANREG_CHECK_COLD inline void fail_finite(std::string_view where, const char* name,
                                                       Real x) {
  fail_with(where, name, " must be finite, got ", detail::Shortest{x});
}

[[noreturn]] MANREG_CHECK_COLD inline void fail_positive(std::string_view where, const char* name,
                                                         Real x) {
  fail_with(where, name, " must be positive and finite, got ", detail::Shortest{x});
}

[[noreturn]] MANREG_CHECK_COLD inline void fail_finite(std::string_view where, const char* name,
                                                       const Vec3& v) {
  fail_with(where, name, " must be finite, got [", detail::Shortest{v.x()}, ", ",
            detail::Shortest{v.y()}, ", ", detail::Shortest{v.z()}, "]");
}

inline void require_finite(std::string_view where, const char* name, Real x) {
  if (!std::isfinite(x)) fail_finite(where, name, x);
}

inline void require_positive(std::string_view where, const char* name, Real x) {
  if (!(std::isfinite(x) && x > 0.0)) fail_positive(where, name, x);
}

inline void require_finite(std::string_view where, const char* name, const Vec3& v) {
  if (!v.allFinite()) fail_finite(where, name, v);
}

// Value and derivatives 0..Order of sum_i c[i] t^i by repeated synthetic division:
// acc[k] ends as the k-th Taylor coefficient at t. Unrolled at every optimisation level:
// acc then lives in registers (at -O2 without the pragmas it stays on the stack, and each
// step waits on a store-to-load forward).
template <int Order>
inline void horner_jet(const Real* c, Real t, Real* d) noexcept {
  Real acc[Order + 1] = {};
#pragma GCC unroll 16
  for (int i = kC - 1; i >= 0; --i) {
#pragma GCC unroll 8
    for (int k = Order; k >= 1; --k) acc[k] = acc[k] * t + acc[k - 1];
    acc[0] = acc[0] * t + c[i];
  }
  Real factorial = 1.0;
#pragma GCC unroll 8
  for (int k = 0; k <= Order; ++k) {
    d[k] = acc[k] * factorial;
    factorial *= static_cast<Real>(k + 1);
  }
}

// Builder for piecewise polynomials: appends pieces in order.
struct PieceList {
  std::vector<Real> durations;
  std::vector<Real> coefficients;

  Real* add(Real duration) {
    durations.push_back(duration);
    coefficients.resize(coefficients.size() + kCh * kC, 0.0);
    return coefficients.data() + coefficients.size() - kCh * kC;
  }
};

// The ConfigError "Trajectory::<where>: <text>" naming `field` and its value.
inline ConfigError error(std::string_view where, std::string_view field, Real value,
                         const detail::Message& text) noexcept {
  detail::Message m;
  m << "Trajectory::" << where << ": " << text.view();
  return detail::error_text(field, value, m);
}

// One polynomial piece: its duration within the bounds and each channel's jet within
// kMaxMagnitude. `what` names the piece in the message ("piece 3", "file.csv:7").
ConfigError piece_error(std::string_view where, std::string_view what, const Real* piece,
                        Real T) noexcept;
void check_piece(const std::string& where, const std::string& what, const Real* piece, Real T);

}  // namespace trajectory_internal
}  // namespace MANREG_ABI
}  // namespace manreg
