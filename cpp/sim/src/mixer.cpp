#include "manreg/mixer.hpp"
#include "clones.hpp"

#include <algorithm>
#include <cmath>

namespace manreg {

namespace {
// Per-motor signs of each torque (see mixer.hpp).
const Vec4 kRollSign{-1.0, -1.0, 1.0, 1.0};
const Vec4 kPitchSign{1.0, -1.0, -1.0, 1.0};
const Vec4 kYawSign{1.0, -1.0, 1.0, -1.0};
}  // namespace

Mixer::Mixer(const VehicleParams& vehicle) : vehicle_(vehicle) {
  vehicle_.validate();
  d_ = vehicle_.arm_length / std::sqrt(2.0);
  c_ = vehicle_.thrust_to_torque;
  quarter_over_d_ = 0.25 / d_;
  quarter_over_c_ = 0.25 / c_;
}

Vec4 Mixer::wrench_from_forces(const Vec4& f) const noexcept {
  // The sign rows as sums and differences of the diagonal pairs (M1, M3) and (M2, M4): the
  // same additions, in the same order, as the vectorized dot products, at a third of the cost.
  const double a = f[0] + f[2], b = f[1] + f[3];
  const double c = f[2] - f[0], e = f[3] - f[1];
  return {a + b, d_ * (c + e), d_ * (e - c), c_ * (a - b)};
}

Vec4 Mixer::forces_from_wrench(const Vec4& w) const noexcept {
  // The columns of the mixing matrix are orthogonal, so its inverse is its transpose
  // scaled column by column.
  return Vec4::Constant(0.25 * w[0]) + (0.25 * w[1] / d_) * kRollSign +
         (0.25 * w[2] / d_) * kPitchSign + (0.25 * w[3] / c_) * kYawSign;
}

template <bool kWrench>
#if defined(__GNUC__)
__attribute__((always_inline))
#endif
inline MixerStatus
Mixer::mix_impl(double thrust, const Vec3& torque, MixerOutput& out) const noexcept {
  const double f_min = vehicle_.motor_thrust_min;
  const double f_max = vehicle_.motor_thrust_max;
  const double range = f_max - f_min;
  MixerStatus status = MixerStatus::ok;

  if (!std::isfinite(thrust) || !torque.allFinite()) {
    out.forces.setConstant(f_min);
    if (kWrench) out.wrench = wrench_from_forces(out.forces);
    out.status = MixerStatus::invalid_input;
    return out.status;
  }

  // 1. roll/pitch.
  Vec4 roll_pitch =
      (quarter_over_d_ * torque.x()) * kRollSign + (quarter_over_d_ * torque.y()) * kPitchSign;
  Vec4 yaw = (quarter_over_c_ * torque.z()) * kYawSign;
  const double rp_spread = roll_pitch.maxCoeff() - roll_pitch.minCoeff();
  if (rp_spread > range) {
    roll_pitch *= range / rp_spread;
    status |= MixerStatus::roll_pitch_scaled;
    if (torque.z() != 0.0) status |= MixerStatus::yaw_reduced;
    yaw.setZero();
  } else {
    // 2. yaw: the largest k in [0, 1] with spread(roll_pitch + k yaw) <= range, i.e. every
    // pair (i, j) keeps roll_pitch_i - roll_pitch_j + k (yaw_i - yaw_j) <= range.
    double k = 1.0;
    // yaw is +-y (M1, M3: +y): every pair with dy > 0 has the same dy, and rounding is
    // monotone, so the tightest pair is the largest roll_pitch_i - roll_pitch_j among them,
    // exactly as the loop over all pairs finds it.
    const double dy = yaw[0] - yaw[1];
    if (dy > 0.0) {
      k = std::min(k, (range - (std::max(roll_pitch[0], roll_pitch[2]) -
                                std::min(roll_pitch[1], roll_pitch[3]))) /
                          dy);
    } else if (dy < 0.0) {
      k = std::min(k, (range - (std::max(roll_pitch[1], roll_pitch[3]) -
                                std::min(roll_pitch[0], roll_pitch[2]))) /
                          -dy);
    }
    k = std::max(k, 0.0);
    if (k < 1.0) {
      yaw *= k;
      status |= MixerStatus::yaw_reduced;
    }
  }

  // 3. thrust into what the differential part leaves.
  const Vec4 differential = roll_pitch + yaw;
  const double lo = f_min - differential.minCoeff();
  const double hi = f_max - differential.maxCoeff();
  double per_motor = 0.25 * thrust;
  if (per_motor > hi) {
    per_motor = hi;
    status |= MixerStatus::thrust_lowered;
  }
  if (per_motor < lo) {  // after the upper clip: lo <= hi up to rounding, and idle wins
    per_motor = lo;
    status |= MixerStatus::thrust_raised;
  }
  // The clamp only removes rounding (range - spread >= 0 up to one ulp).
  out.forces = (Vec4::Constant(per_motor) + differential).cwiseMax(f_min).cwiseMin(f_max);
  if (kWrench) out.wrench = wrench_from_forces(out.forces);
  out.status = status;
  return status;
}

MixerStatus Mixer::mix(double thrust, const Vec3& torque, MixerOutput& out) const noexcept {
  return mix_impl<true>(thrust, torque, out);
}

MANREG_AVX_CLONES MixerStatus Mixer::mix_forces(double thrust, const Vec3& torque,
                                                MixerOutput& out) const noexcept {
  return mix_impl<false>(thrust, torque, out);
}

}  // namespace manreg
