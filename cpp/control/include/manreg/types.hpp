// Fixed-size types and small helpers shared by every part of manreg.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>

namespace manreg {

using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;
using Vec4 = Eigen::Vector4d;
using Mat3 = Eigen::Matrix3d;
// The paper's linear state z = [p; v; psi] (NED, SI).
using Vec7 = Eigen::Matrix<double, 7, 1>;
using Mat7 = Eigen::Matrix<double, 7, 7>;

// Offsets into z = [p; v; psi].
namespace zi {
constexpr int p = 0;
constexpr int v = 3;
constexpr int psi = 6;
}  // namespace zi

constexpr double kPi = 3.14159265358979323846;

// Wraps an angle to (-pi, pi]. Non-finite input gives 0 so that it never spreads NaN.
inline double wrap_angle(double a) noexcept {
  if (!std::isfinite(a)) return 0.0;
  if (a > -kPi && a <= kPi) return a;
  double w = std::remainder(a, 2.0 * kPi);  // in [-pi, pi]
  if (w <= -kPi) w += 2.0 * kPi;
  return w;
}

template <typename Derived>
inline bool all_finite(const Eigen::MatrixBase<Derived>& m) noexcept {
  return m.allFinite();
}

}  // namespace manreg
