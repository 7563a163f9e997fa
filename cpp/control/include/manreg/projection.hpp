// The projection operator pi(z) = argmin_tau ||z - z_d(tau)||_P^2 (paper eq. 12):
// a precomputed table of whitened samples plus safeguarded Newton refinement.
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <vector>

#include "manreg/aligned_allocator.hpp"
#include "manreg/config_error.hpp"
#include "manreg/memory.hpp"
#include "manreg/real.hpp"
#include "manreg/trajectory.hpp"
#include "manreg/types.hpp"

namespace manreg {
inline namespace MANREG_ABI {

class Projector;
namespace projection {  // the projector's parts (cpp/control/src)
struct Table;
struct Refine;
struct BranchAndBound;
struct Tube;
struct SampleJets;
struct TubeGrid;
inline constexpr int kCompetitorRuns = 4;  // runs of competitor blocks per tube cell
inline constexpr int kCapsuleLevels = 5;   // capsules of 1, 2, 4, 8 and 16 blocks
}  // namespace projection

enum class ProjectionStatus : std::uint8_t {
  converged = 0,        // interior minimum, |g| and |delta tau| small
  clamped_start,        // finite maneuver, KKT at tau = 0
  clamped_end,          // finite maneuver, KKT at tau = T
  degenerate,           // z_d' = 0 there, or several tau equally close: tau valid, not unique
  fell_back_to_global,  // warm Newton failed; the global result is returned
  not_converged,        // iteration or evaluation cap hit; best tau found is returned
  invalid_input,        // non-finite z or tau_prev; tau is the previous (or 0)
};

const char* to_string(ProjectionStatus status) noexcept;

// The global search (project_global, project_after, and project_warm when it falls back) is
// a branch-and-bound with sound lower bounds of the cost on every table interval. Its answer
// costs at most
//   c_min + max(hysteresis, kProjectionRelativeTolerance) c_min
//         + kProjectionAbsoluteTolerance (1 + z^T P z)
// (c_min the true minimum; with a hint, hysteresis_cost more), unless the evaluation cap
// kProjectionEvaluationCap was hit first: then the status is not_converged and the answer is
// the best point found. Costs within the relative tolerance are ties (they go to the hint).
inline constexpr Real kProjectionRelativeTolerance = by_scalar(1e-12, 1e-5f);
inline constexpr Real kProjectionAbsoluteTolerance = by_scalar(1e-15, 1e-8f);
inline constexpr int kProjectionEvaluationCap = 300;

struct ProjectionResult {
  Real tau = 0.0;       // unwrapped for periodic maneuvers (near tau_prev when given)
  Real cost = 0.0;      // ||z - z_d(tau)||_P^2
  Real gradient = 0.0;  // d cost / d tau / 2 = -(z - z_d)^T P z_d'
  int iterations = 0;   // Newton iterations
  int evaluations = 0;  // trajectory evaluations
  ProjectionStatus status = ProjectionStatus::converged;
};

struct ProjectorOptions {
  int table_size = 0;                            // samples over one duration; 0 = auto (about 2000)
  int max_iterations = 8;                        // Newton cap
  Real tau_tolerance = by_scalar(1e-10, 1e-5f);  // s, stop when |delta tau| is below
  Real gradient_tolerance =
      by_scalar(1e-13, 5e-5f);  // where the cost is flat in tau (the Newton step says
                                // nothing), stop when |g| <= tol * (1 + ||z_d'||_P^2)
  Real warm_window = 0.0;  // s, half-width of the warm bracket; 0 = max(4 table spacings, 0.05 s)
  Real hysteresis =
      by_scalar(1e-9, 1e-4f);  // relative cost; ties within it go to the candidate near tau_prev
  // Absolute cost. With a hint (tau_prev), a minimum whose cost is within this of the best
  // is chosen when it lies nearer the hint: a branch is kept until another part of the
  // curve is closer by this much (a rest-to-rest maneuver that ends where it starts).
  Real hysteresis_cost = 0.0;
  Real degenerate_speed = by_scalar(1e-9, 1e-5f);  // ||z_d'||_P below this is degenerate

  void validate() const;               // throws std::invalid_argument
  ConfigError check() const noexcept;  // the same check as a value
};

struct UniquenessTube {
  Real c_star = 0.0;      // pi is unique where ||z - z_d||_P^2 < c_star
  Real rho_local = 0.0;   // min over tau of the radius of curvature of W z_d,
                          // ||z_d'||_P^3 / ||z_d' ^ z_d''||_P (>= ||z_d'||_P^2 / ||z_d''||_P)
  Real bottleneck = 0.0;  // smallest P-distance between parts of the curve far apart in tau
                          // (or apart by a turn of the yaw circle)
};

class Projector {
 public:
  // P must be symmetric positive definite; throws std::invalid_argument otherwise.
  Projector(Trajectory trajectory, const Mat7& P, const ProjectorOptions& options = {});
  // The heap a Projector of `trajectory` with `table_size` samples (0: auto) holds, an upper
  // bound exact but for the knot lists (sized for a jump at every piece boundary).
  static MemoryUse memory(const Trajectory& trajectory, int table_size) noexcept;
  // What the constructor would refuse, as a value (ok(): it builds).
  static ConfigError check(const Trajectory& trajectory, const Mat7& P,
                           const ProjectorOptions& options) noexcept;

  // Global search: the table scan and Newton polish of its best minima give an upper bound,
  // then a branch-and-bound over the table intervals certifies it (tolerance above).
  // tau_hint (optional): ties break toward it, and for periodic maneuvers the
  // unwrapped tau nearest to it is returned.
  ProjectionResult project_global(
      const Vec7& z, Real tau_hint = std::numeric_limits<Real>::quiet_NaN()) const noexcept;
  // The global search restricted to tau >= tau_min on a finite maneuver: the best point
  // of [tau_min, T], possibly tau_min itself (a plain scan of the samples there, Newton
  // polish, the dip walk). The plain global search on a periodic maneuver or when
  // tau_min <= 0. Keeps a maneuver from rewinding (ControllerConfig::max_rewind).
  ProjectionResult project_after(const Vec7& z, Real tau_min) const noexcept;
  // Control-loop mode: safeguarded Newton in a bracket around tau_prev; falls back to
  // the global search when it fails or leaves the tube.
  ProjectionResult project_warm(const Vec7& z, Real tau_prev) const noexcept;

  // ||z - z_d(tau)||_P^2 (yaw error wrapped), independent of the table.
  Real cost(const Vec7& z, Real tau) const noexcept;

  // A sequence of queries (rows of Z, N x 7 row-major). warm: each from the previous
  // answer, the first global from tau0 (NaN: no hint), or warm from tau0 when first_warm
  // (a chain continued in chunks). Writes n entries.
  void project_sequence(const Real* Z, int n, bool warm, Real tau0, ProjectionResult* out,
                        bool first_warm = false) const noexcept;

  UniquenessTube uniqueness_tube() const;

  const Trajectory& trajectory() const noexcept { return trajectory_; }
  const Mat7& metric() const noexcept { return P_; }
  const ProjectorOptions& options() const noexcept { return options_; }
  int table_size() const noexcept { return table_size_; }
  Real table_spacing() const noexcept { return spacing_; }

 private:
  friend struct projection::Table;           // the sample table and its scan
  friend struct projection::Refine;          // the exact cost, Newton on it, knots
  friend struct projection::BranchAndBound;  // the global search's certificate
  friend struct projection::Tube;            // the warm answer's certificate

  // The constructor's build steps, in order (projection_table.cpp, projection_tube.cpp).
  void build_metric(const Mat7& P);                // splits off yaw (P checked by check())
  void find_knots();                               // where the state jumps
  void size_table();                               // size, spacing, storage, the warm window
  projection::SampleJets fill_samples();           // the whitened samples
  void bound_intervals();                          // speed, acceleration, yaw rate per interval
  void bound_blocks();                             // knot jumps, block and group radii
  void build_tube(projection::SampleJets&& jets);  // the uniqueness tube (takes the jets)
  void bound_capsules();                           // the competitor blocks' capsules
  projection::TubeGrid tube_grid(projection::SampleJets&& jets);
  Vec7 whiten(const Vec7& tangent) const;  // a tangent in the table's coordinates

  Trajectory trajectory_;
  Mat7 P_;
  Mat7 W_;  // upper triangular, W^T W = P
  ProjectorOptions options_;
  int table_size_ = 0;
  Real spacing_ = 0.0;
  // Whitened samples, structure of arrays, rows of table_stride_ (table_size_ + padding):
  // rows 0-5 U [p; v](tau_i), row 6 s b.[p; v](tau_i), row 7 s wrap(psi_d(tau_i)), with the
  // split cost = ||U e_pv||^2 + (s (wrap(e_psi) + b.e_pv))^2 (U^T U = Schur complement of
  // P_psipsi, b = P_pv,psi / P_psipsi, s = sqrt(P_psipsi)) so that yaw is wrapped alone.
  std::vector<Real, AlignedAllocator<Real, 16>> table_;
  int table_stride_ = 0;
  Eigen::Matrix<Real, 6, 6> scan_U_ = Eigen::Matrix<Real, 6, 6>::Identity();
  Eigen::Matrix<Real, 6, 1> yaw_coupling_ = Eigen::Matrix<Real, 6, 1>::Zero();  // s b
  Real yaw_scale_ = 1.0;                                                        // s
  bool yaw_coupled_ = false;  // b != 0: P couples yaw with p, v
  bool axis_blocks_ = false;  // P only couples p_i with v_i (the Lyapunov metrics): fast path
  Real block_pp_[3] = {}, block_pv_[3] = {}, block_vv_[3] = {}, block_yy_ = 0.0;  // its entries
  Real warm_window_ = 0.0;  // s, resolved from options
  Real max_speed_ = 0.0;    // max ||z_d'||_P over the table
  Real max_accel_ = 0.0;    // max ||z_d''||_P over the table
  // Per table interval [tau_k, tau_k+1]: bounds on ||z_d'||_P and ||z_d''||_P across it.
  std::vector<Real> interval_speed_, interval_accel_;
  // ... and a lower bound on ||z_d'||_P and an upper bound on s |psi_d'| (the whitened yaw
  // rate alone) across it: the branch-and-bound's convexity and yaw-kink tests.
  std::vector<Real> interval_min_speed_, interval_yaw_rate_;
  // ... and a bound on ||z_d'''||_P where z_d'' is continuous (construction only: kept per
  // block below).
  std::vector<Real> interval_jerk_;
  Real max_yaw_rate_ = 0.0;  // rad/s, bound on |psi_d'|
  // Branch-and-bound blocks (kPruneBlock intervals) and groups (kPruneGroup blocks): every
  // curve point of the span lies within this lattice distance (whitened, yaw modulo a turn)
  // of the span's anchor sample (its middle one), jumps at knots included.
  // The pruned scan uses the same radii.
  std::vector<Real> bound_block_radius_, bound_group_radius_;
  // The largest interval_speed_, interval_accel_, interval_yaw_rate_, interval_jerk_ of each
  // block.
  std::vector<Real> bound_block_speed_, bound_block_accel_, bound_block_yaw_rate_,
      bound_block_jerk_;
  // The sum of the jumps of ||z_d''||_P at piece boundaries in each block (0 for a smooth
  // curve): with bound_block_jerk_, the branch-and-bound's Taylor bound.
  std::vector<Real> bound_block_accel_jump_;
  // Local tube: at tau near k * far_spacing_, a warm answer with cost below far_cost_[k] is
  // the unique minimizer (no far part as close: local bottleneck / 2; no second critical
  // point on the near part: where normal hyperplanes meet).
  std::vector<Real> far_cost_;
  // The second certificate (projection_tube.hpp): with the few table blocks
  // competitor_blocks_[k] (runs [begin, end) of block indices, in pairs) checked against the
  // query, a warm answer with cost below competitor_cost_[k] is the unique minimizer.
  std::vector<Real> competitor_cost_;
  // (uint16: runs exist only where a tube cell fits in a few blocks, i.e. tables of fewer
  // than 65,536 blocks.)
  std::vector<std::array<std::uint16_t, 2 * projection::kCompetitorRuns>> competitor_blocks_;
  // ... with only the first t + 1 runs checked, a warm answer with cost below
  // competitor_cost_[k] * competitor_tiers_[k][t] / 256 is the unique minimizer (the runs are
  // kept in the order the tube's greedy first took a block of each).
  std::vector<std::array<std::uint8_t, projection::kCompetitorRuns - 1>> competitor_tiers_;
  // The competitor blocks' capsules (Tube::certify): for the aligned spans of 2^l blocks
  // (level l < kCapsuleLevels; level l's B >> l spans from capsule_offset_[l]), a radius
  // around the chord between the span's first and last table samples (yaw: the first's plus
  // the wrapped difference) that holds every curve point of the span, yaw unwrapped along it
  // (inf: none, as where the yaw turns by half a turn in a table interval or P couples yaw).
  std::vector<Real> capsule_radius_;
  int capsule_offset_[projection::kCapsuleLevels] = {};
  Real far_spacing_ = 0.0;
  Real inverse_far_spacing_ = 0.0, inverse_duration_ = 0.0;  // multiplications in far_cost_at
  // Piece boundaries where the state jumps (periodic: with 0 and T). Real data jumps there by
  // its rounding and a minimum can sit at a one-sided limit: both sides are checked.
  std::vector<Real> knots_;
  std::vector<Real> knot_jump_;   // lattice distance between the two sides of each knot
  Real max_interval_jump_ = 0.0;  // the largest sum of knot jumps inside one table interval
  UniquenessTube tube_;
};

}  // namespace MANREG_ABI
}  // namespace manreg
