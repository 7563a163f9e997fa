// Fixed-size types and small helpers shared by every part of manreg.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>

#include "manreg/real.hpp"

namespace manreg {
inline namespace MANREG_ABI {

using Vec2 = Eigen::Matrix<Real, 2, 1>;
using Vec3 = Eigen::Matrix<Real, 3, 1>;
using Vec4 = Eigen::Matrix<Real, 4, 1>;
using Mat3 = Eigen::Matrix<Real, 3, 3>;
// The paper's linear state z = [p; v; psi] (NED, SI).
using Vec7 = Eigen::Matrix<Real, 7, 1>;
using Mat7 = Eigen::Matrix<Real, 7, 7>;

// Offsets into z = [p; v; psi].
namespace zi {
constexpr int p = 0;
constexpr int v = 3;
constexpr int psi = 6;
}  // namespace zi

constexpr Real kPi = Real(3.14159265358979323846);

// Wraps an angle to (-pi, pi]. Non-finite input gives 0 so that it never spreads NaN.
inline Real wrap_angle(Real a) noexcept {
  if (!std::isfinite(a)) return Real(0);
  if (a > -kPi && a <= kPi) return a;
  Real w = std::remainder(a, Real(2) * kPi);  // in [-pi, pi]
  if (w <= -kPi) w += Real(2) * kPi;
  return w;
}

template <typename Derived>
inline bool all_finite(const Eigen::MatrixBase<Derived>& m) noexcept {
  return m.allFinite();
}

}  // namespace MANREG_ABI
}  // namespace manreg
