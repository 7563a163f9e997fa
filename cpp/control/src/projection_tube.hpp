// The uniqueness tube: where a warm answer is certified as the global minimizer (a local
// radius per grid sample, far_cost_at), and the reported bottleneck and c_star.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

#include "manreg/projection.hpp"
#include "projection_table.hpp"

namespace manreg::projection {

// The bottleneck is O(M^2) over at most this many samples (construction only).
inline constexpr int kMaxFarSamples = 512;

// Every stride-th table sample, with what the tube's O(M^2) passes need of it.
struct TubeGrid {
  int M = 0;       // grid samples
  int stride = 1;  // table samples per grid step
  bool periodic = false;
  double yaw_scale = 1.0;          // s = sqrt(P_psipsi)
  std::vector<double> coarse;      // 8 rows of M: the table's rows at the grid samples
  std::vector<double> cum;         // cumulative turning of the whitened tangent
  std::vector<double> cum_yaw;     // yaw, unwrapped along the curve
  std::vector<Vec7> unit;          // unit whitened tangent, zero where at rest
  std::vector<char> free_point;    // competes without being critical (an end, at rest)
  std::vector<double> cell_slack;  // how far a curve point can lie from its grid sample
  double period_yaw = 0.0;         // yaw gained over one period (periodic only)
  double total_turning = 0.0;      // of the tangent over the curve (periodic: closed)
};

// Per grid sample: the squared distance to the nearest part of the curve reached only with the
// tangent turning by more than pi/2, the yaw by more than pi, or another turn of the yaw circle.
std::vector<double> far_bottleneck2(const TubeGrid& grid);
// Per grid sample m: a radius r_m such that a state within r_m of c(tau_m) has no second
// minimizer, its cell slack taken off (negative: none).
std::vector<double> local_radii(const TubeGrid& grid);

struct Tube {
  // The local tube's cost bound at tau: a warm answer there with a lower cost is the unique
  // minimizer.
  static double far_cost_at(const Projector& s, double tau) noexcept {
    const int M = static_cast<int>(s.far_cost_.size());
    if (M == 0) return kInf;
    const double T = s.trajectory_.duration();
    if (s.trajectory_.periodic()) tau -= T * std::floor(tau * s.inverse_duration_);
    long k = static_cast<long>(tau * s.inverse_far_spacing_ + 0.5);  // tau >= 0 here
    if (s.trajectory_.periodic()) {
      k %= M;
      if (k < 0) k += M;
    } else {
      k = std::min<long>(std::max<long>(k, 0), M - 1);
    }
    return s.far_cost_[static_cast<std::size_t>(k)];
  }
};

}  // namespace manreg::projection
