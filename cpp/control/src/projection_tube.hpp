// The uniqueness tube: where a warm answer is certified as the global minimizer (a local
// radius per grid sample, far_cost_at), and the reported bottleneck and c_star.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "manreg/projection.hpp"
#include "manreg/real.hpp"
#include "newton_1d.hpp"
#include "projection_table.hpp"

namespace manreg {
inline namespace MANREG_ABI {
namespace projection {

// The bottleneck is O(M^2) over at most this many samples (construction only).
inline constexpr int kMaxFarSamples = 512;

// Every stride-th table sample, with what the tube's O(M^2) passes need of it. Built from
// the table itself (rows read in place) and the samples' jets (their storage reused), so that
// construction holds no copy of either.
struct TubeGrid {
  int M = 0;       // grid samples
  int stride = 1;  // table samples per grid step
  int table_size = 0;
  bool periodic = false;
  Real yaw_scale = 1.0;         // s = sqrt(P_psipsi)
  const Real* table = nullptr;  // the projector's 8 rows of row_stride samples
  std::size_t row_stride = 0;
  std::vector<Real> cum;         // cumulative turning of the whitened tangent
  std::vector<Real> cum_yaw;     // yaw, unwrapped along the curve
  std::vector<Vec7> unit;        // unit whitened tangent, zero where at rest
  std::vector<char> free_point;  // competes without being critical (an end, at rest)
  std::vector<Real> cell_slack;  // how far a curve point can lie from its grid sample
  Real period_yaw = 0.0;         // yaw gained over one period (periodic only)
  Real total_turning = 0.0;      // of the tangent over the curve (periodic: closed)
  // Row r of the table at the grid samples: row(r)[j * stride] is grid sample j's.
  const Real* row(int r) const noexcept { return table + static_cast<std::size_t>(r) * row_stride; }
};

// The smallest squared distance, over the grid, to the nearest part of the curve reached only
// with the tangent turning by more than pi/2, the yaw by more than pi, or another turn of the
// yaw circle (inf: none).
Real far_bottleneck2(const TubeGrid& grid);
// The second certificate: where the tube is limited by a few far parts of the curve, those
// parts' table blocks (at most kCompetitorBlocks, in kCompetitorRuns runs of consecutive
// blocks; begin == end: none) are checked against the query by the branch-and-bound's
// bounds, and the radius without them is the larger competitor radius.
inline constexpr int kCompetitorBlocks = 16;
struct CompetitorRuns {
  int begin[kCompetitorRuns] = {}, end[kCompetitorRuns] = {};
};
// Runs packed as the projector keeps them: begin, end pairs.
using PackedRuns = std::array<std::uint16_t, 2 * kCompetitorRuns>;
// Whether a table of N samples can have competitor runs (its tube cells fit in a few of
// its 4 to 65,535 blocks): then the projector keeps the capsules of its blocks too.
inline bool competitor_runs_possible(int N) noexcept {
  const int stride = (N + kMaxFarSamples - 1) / kMaxFarSamples;
  const int reach = (stride + 1) / 2;
  const int blocks = (N + kPruneBlock - 1) / kPruneBlock;
  return !(2 * reach > kCompetitorBlocks * kPruneBlock || blocks < 4 || blocks > 65535);
}
// The capsules of a table of `blocks` blocks: sum over the levels of blocks >> l.
inline int capsule_count(int blocks) noexcept {
  int n = 0;
  for (int l = 0; l < kCapsuleLevels; ++l) n += blocks >> l;
  return n;
}
// The competitor tube's tiers: with only the first t + 1 runs checked, the bound is the
// competitor bound times tier[t] / 256 (rounded down; 0: none).
using RunTiers = std::array<std::uint8_t, kCompetitorRuns - 1>;
// Per grid sample m, their cell slack taken off (negative: none):
//  local       a radius r_m such that a state within r_m of c(tau_m) has no second minimizer;
//  competitor  the same with the cells of runs[m]'s blocks left out (at least local);
//  tiers       the same with the cells of its first runs' blocks only (the runs in the order
//              the greedy first took a block of each).
struct TubeRadii {
  std::vector<Real> local, competitor;
  std::vector<PackedRuns> runs;
  std::vector<RunTiers> tiers;
};
TubeRadii tube_radii(const TubeGrid& grid);

struct Tube {
  // The grid sample of tau.
  static std::size_t cell(const Projector& s, Real tau) noexcept {
    const int M = static_cast<int>(s.far_cost_.size());
    const Real T = s.trajectory_.duration();
    if (s.trajectory_.periodic()) tau -= T * std::floor(tau * s.inverse_duration_);
    long k = static_cast<long>(tau * s.inverse_far_spacing_ + 0.5);  // tau >= 0 here
    if (s.trajectory_.periodic()) {
      k %= M;
      if (k < 0) k += M;
    } else {
      k = std::min<long>(std::max<long>(k, 0), M - 1);
    }
    return static_cast<std::size_t>(k);
  }

  // The local tube's cost bound at tau: a warm answer there with a lower cost is the unique
  // minimizer.
  static Real far_cost_at(const Projector& s, Real tau) noexcept {
    if (s.far_cost_.empty()) return kInf;
    return s.far_cost_[cell(s, tau)];
  }
  // The competitor tube's bound at tau (at least far_cost_at's).
  static Real competitor_cost_at(const Projector& s, Real tau) noexcept {
    if (s.competitor_cost_.empty()) return kInf;
    return s.competitor_cost_[cell(s, tau)];
  }

  // Is the strict local minimum r (a warm answer, P without yaw coupling) the global one,
  // up to `slack`? Inside the local tube it is; inside the competitor tube it is when the
  // competitor blocks hold no point better than it by more than the search's tolerance plus
  // slack (their bounds, and at most `cap` evaluations to refine them; false if the cap is
  // hit or such a point found). slack: the branch hysteresis (hysteresis_cost), which lets a
  // warm answer keep its branch beside another part of the curve as close (a maneuver that
  // ends at rest where it started).
  static bool certify(const Projector& s, const Vec7& z, const Solve& r, int cap, int& evaluations,
                      Real slack = 0.0) noexcept;

  // [a, b] (table times) around the answer r where no point costs less than r (a == b:
  // none): from r's curvature H and bounds on the speed, acceleration and third derivative
  // of the curve, without a knot or the yaw wrap inside.
  static void window(const Projector& s, const Solve& r, Real& a, Real& b) noexcept;
};

}  // namespace projection
}  // namespace MANREG_ABI
}  // namespace manreg
