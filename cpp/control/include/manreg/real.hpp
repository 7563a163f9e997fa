// The control library's scalar, chosen once per build (CMake: MANREG_CONTROL_SCALAR, double
// by default; float defines MANREG_CONTROL_FLOAT for the library and its users). Every control
// declaration lives in manreg::MANREG_ABI (inline: users write manreg::Controller), f32 or
// f64, so a float and a double build can never be linked as one another.
#pragma once

#include <limits>

#if defined(MANREG_CONTROL_FLOAT)
#define MANREG_ABI f32
#else
#define MANREG_ABI f64
#endif

namespace manreg {
inline namespace MANREG_ABI {

#if defined(MANREG_CONTROL_FLOAT)
using Real = float;
#else
using Real = double;
#endif

constexpr Real kEps = std::numeric_limits<Real>::epsilon();  // 2.2e-16 or 1.2e-7

// A positive floor below every meaningful value, to divide by or to keep a bound positive.
#if defined(MANREG_CONTROL_FLOAT)
constexpr Real kTiny = std::numeric_limits<float>::min();
#else
constexpr Real kTiny = 1e-300;
#endif

// A tolerance by scalar: the double build's value (the one it always had) or the float
// build's, chosen as about as many float roundoffs as float can resolve (the tables in
// embedded/README.md list them).
constexpr Real by_scalar(double for_double, float for_float) noexcept {
#if defined(MANREG_CONTROL_FLOAT)
  return (void)for_double, for_float;
#else
  return (void)for_float, for_double;
#endif
}

}  // namespace MANREG_ABI
}  // namespace manreg
