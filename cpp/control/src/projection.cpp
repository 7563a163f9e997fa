// The projection operator pi(z) = argmin_tau ||z - z_d(tau)||_P^2: the constructor's build
// steps in order, and the three search modes. The parts, each with its own tests:
//   projection_table   the whitened sample table and its (pruned, SIMD) scan
//   newton_1d          the safeguarded 1-D Newton solver
//   projection_refine  the exact cost at one tau, Newton on it, knots, the candidate polish
//   branch_and_bound   the global search's certificate
//   projection_tube    the uniqueness tube (the warm answer's certificate)
// A table of whitened samples finds every basin of the cost (global mode); safeguarded
// Newton on g(tau) = d(cost)/dtau / 2 = 0 refines a basin to machine precision (both modes).
#include "manreg/projection.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "branch_and_bound.hpp"
#include "cold.hpp"
#include "manreg/real.hpp"
#include "newton_1d.hpp"
#include "projection_refine.hpp"
#include "projection_table.hpp"
#include "projection_tube.hpp"
#include "require.hpp"

namespace manreg {
inline namespace MANREG_ABI {

namespace {

using projection::BranchAndBound;
using projection::kBlock;
using projection::kFlatHessian;
using projection::kInf;
using projection::kMaxCandidates;
using projection::kMaxTableSize;
using projection::kPolishIterations;
using projection::Point;
using projection::Refine;
using projection::Solve;
using projection::Table;
using projection::Tube;

// Evaluations the warm answer's second certificate may spend before it falls back.
constexpr int kWarmCompetitorCap = 24;
// Times the warm bracket may move on when its answer is pressed against an open edge.
constexpr int kWarmShifts = 4;

// Cyclic or plain distance between two times.
Real tau_distance(Real a, Real b, Real period, bool periodic) noexcept {
  Real d = std::abs(a - b);
  if (periodic) {
    d = std::fmod(d, period);
    d = std::min(d, period - d);
  }
  return d;
}

MANREG_PROJECTION_INLINE ProjectionResult to_result(const Solve& r) noexcept {
  ProjectionResult out;
  out.tau = r.p.tau;
  out.cost = r.p.cost;
  out.gradient = r.p.g;
  out.iterations = r.iterations;
  out.evaluations = r.evaluations;
  out.status = r.status;
  return out;
}

bool too_slow(const Projector& s, const Point& p) noexcept {
  const Real d = s.options().degenerate_speed;
  return p.speed2 < d * d;
}

// tau into the domain: [0, T) for a periodic curve (then unwrapped near the hint), [0, T].
Real place(const Projector& s, Real tau, Real hint, bool has_hint) noexcept {
  const Real T = s.trajectory().duration();
  if (!s.trajectory().periodic()) return std::min(std::max<Real>(tau, 0.0), T);
  tau -= T * std::floor(tau / T);
  if (!(tau >= 0.0 && tau < T)) tau = 0.0;
  if (has_hint) tau += T * std::round((hint - tau) / T);
  return tau;
}

ProjectionResult invalid(const Projector& s, Real tau) noexcept {
  ProjectionResult out;
  if (!std::isfinite(tau)) tau = 0.0;
  if (!s.trajectory().periodic())
    tau = std::min(std::max<Real>(tau, 0.0), s.trajectory().duration());
  out.tau = tau;
  out.status = ProjectionStatus::invalid_input;
  return out;
}

// Never a success on a value that is not finite (a finite z far out overflows the cost).
MANREG_PROJECTION_INLINE ProjectionResult checked(const Projector& s, const ProjectionResult& r,
                                                  Real fallback) noexcept {
  if (std::isfinite(r.tau) && std::isfinite(r.cost) && std::isfinite(r.gradient)) return r;
  ProjectionResult out = invalid(s, std::isfinite(r.tau) ? r.tau : fallback);
  out.evaluations = r.evaluations;
  return out;
}

}  // namespace

const char* to_string(ProjectionStatus status) noexcept {
  switch (status) {
    case ProjectionStatus::converged:
      return "converged";
    case ProjectionStatus::clamped_start:
      return "clamped_start";
    case ProjectionStatus::clamped_end:
      return "clamped_end";
    case ProjectionStatus::degenerate:
      return "degenerate";
    case ProjectionStatus::fell_back_to_global:
      return "fell_back_to_global";
    case ProjectionStatus::not_converged:
      return "not_converged";
    case ProjectionStatus::invalid_input:
      return "invalid_input";
  }
  return "unknown";
}

void ProjectorOptions::validate() const { detail::raise_if(check()); }

MANREG_COLD ConfigError ProjectorOptions::check() const noexcept {
  detail::Checker c;
  auto require = [&c](bool ok, const char* field, Real value, const char* what) {
    c.require(ok, field, value, what);
  };
  require(table_size == 0 || (table_size >= 8 && table_size <= kMaxTableSize),
          "ProjectorOptions.table_size", table_size, "must be 0 (auto) or in [8, 10000000]");
  require(max_iterations >= 1 && max_iterations <= 1000, "ProjectorOptions.max_iterations",
          max_iterations, "must be in [1, 1000]");
  require(tau_tolerance > 0.0 && std::isfinite(tau_tolerance), "ProjectorOptions.tau_tolerance",
          tau_tolerance, "must be positive and finite");
  require(gradient_tolerance >= 0.0 && std::isfinite(gradient_tolerance),
          "ProjectorOptions.gradient_tolerance", gradient_tolerance, "must be >= 0 and finite");
  require(warm_window >= 0.0 && std::isfinite(warm_window), "ProjectorOptions.warm_window",
          warm_window, "must be >= 0 (0 = auto) and finite");
  require(hysteresis >= 0.0 && hysteresis < 1.0, "ProjectorOptions.hysteresis", hysteresis,
          "must be in [0, 1)");
  require(hysteresis_cost >= 0.0 && std::isfinite(hysteresis_cost),
          "ProjectorOptions.hysteresis_cost", hysteresis_cost, "must be >= 0 and finite");
  require(degenerate_speed >= 0.0 && std::isfinite(degenerate_speed),
          "ProjectorOptions.degenerate_speed", degenerate_speed, "must be >= 0 and finite");
  return c.result();
}

// ------------------------------------------------------------------------------ construction

MANREG_COLD Projector::Projector(Trajectory trajectory, const Mat7& P,
                                 const ProjectorOptions& options)
    : trajectory_(std::move(trajectory)), P_(P), options_(options) {
  detail::raise_if(check(trajectory_, P, options_));
  build_metric(P);  // projection_table.cpp
  find_knots();
  size_table();
  projection::SampleJets jets = fill_samples();
  bound_intervals();
  bound_blocks();
  build_tube(std::move(jets));  // projection_tube.cpp: frees the jets once its grid is built
  bound_capsules();             // projection_tube.cpp
}

UniquenessTube Projector::uniqueness_tube() const { return tube_; }

// ------------------------------------------------------------------------------ queries

Real Projector::cost(const Vec7& z, Real tau) const noexcept {
  if (!z.allFinite() || !std::isfinite(tau)) return kInf;
  Point p;
  Refine::evaluate(*this, z, tau, p);
  return p.cost;
}

ProjectionResult Projector::project_global(const Vec7& z, Real tau_hint) const noexcept {
  const bool has_hint = std::isfinite(tau_hint);
  if (!z.allFinite()) return invalid(*this, has_hint ? tau_hint : 0.0);
  const bool periodic = trajectory_.periodic();
  const Real T = trajectory_.duration();

  const Table::Query q = Table::prepare(*this, z);
  Table::Scan scan;
  if (yaw_coupled_)
    Table::scan<true>(*this, q, scan);
  else
    Table::scan_pruned(*this, q, has_hint ? options_.hysteresis_cost : 0.0, scan);

  const Real tie = Table::tie_tolerance(*this);
  // Flat over the whole table: every tau is as close as any other (circle centre at rest).
  if (scan.max_cost - scan.min_cost <= tie * scan.max_cost) {
    const Real tau =
        has_hint ? place(*this, tau_hint, tau_hint, true) : Table::sample_tau(*this, scan.argmin);
    Solve s;
    Refine::evaluate(*this, z, tau, s.p);
    s.evaluations = 1;
    s.status = ProjectionStatus::degenerate;
    return to_result(s);
  }

  // Polish the best two basins, and any other that sampling error (or, with a hint, the
  // branch hysteresis) could make the chosen one.
  const Real held = has_hint ? options_.hysteresis_cost : 0.0;
  Solve solved[kMaxCandidates + 1];
  int bracket[kMaxCandidates + 1];  // the table sample each was polished from (-1: none)
  int count = 0, evaluations = 0;
  const Real h = spacing_;
  for (int k = 0; k < scan.count; ++k) {
    const Real c = scan.cand[k].cost;
    const Real margin =
        0.5 * (max_speed_ * max_speed_ + (std::sqrt(c) + max_speed_ * h) * max_accel_) * h * h;
    if (k >= 2 && c - margin > scan.cand[0].cost + held) continue;
    solved[count] = Refine::polish(*this, z, scan.cand[k].index);
    bracket[count] = scan.cand[k].index;
    evaluations += solved[count].evaluations;
    ++count;
  }
  // The branch hysteresis compares the best with the hint's own branch, which the scan's
  // few candidates can miss where the cost is flat (a maneuver at rest at one point twice,
  // before and after a figure: every sample of both rests costs the same up to rounding).
  if (held > 0.0) {
    const int N = table_size_;
    auto at = [&](int j) { return periodic ? ((j % N) + N) % N : j; };
    // Near a scan candidate: polished already, or too costly to be held.
    auto covered = [&](int j) {
      for (int k = 0; k < scan.count; ++k) {
        const int d = std::abs(scan.cand[k].index - j);
        if (d <= 1 || (periodic && d >= N - 1)) return true;
      }
      return false;
    };
    const Real local = place(*this, tau_hint, tau_hint, true);
    const Real wrapped = periodic ? local - T * std::floor(local / T) : local;
    int i = at(
        std::min(std::max(static_cast<int>(std::lround(wrapped / h)), 0), N - (periodic ? 0 : 1)));
    // Down the sampled cost from the hint to its basin's sampled minimum, then polish.
    bool skip = covered(i);
    Real c = Table::sample_cost(*this, q, i);
    for (int step = 0; !skip && step < N; ++step) {
      const Real cl = (periodic || i >= 1) ? Table::sample_cost(*this, q, at(i - 1)) : kInf;
      const Real cr = (periodic || i + 1 < N) ? Table::sample_cost(*this, q, at(i + 1)) : kInf;
      if (!(cl < c) && !(cr < c)) break;
      i = cl < cr ? at(i - 1) : at(i + 1);
      c = std::min(cl, cr);
      skip = covered(i);
    }
    if (!skip) {
      const Solve r = Refine::polish(*this, z, i);
      evaluations += r.evaluations;
      if (r.status != ProjectionStatus::not_converged) {
        bracket[count] = -1;
        solved[count++] = r;
      }
    }
  }
  int best = 0;
  for (int k = 1; k < count; ++k)
    if (solved[k].p.cost < solved[best].p.cost) best = k;
  // The best one's polish bracket, when its Newton converged to a critical point there.
  const bool critical = bracket[best] >= 0 && solved[best].status == ProjectionStatus::converged &&
                        solved[best].p.H > 0.0;
  const bool certified = BranchAndBound::certify(*this, z, q, scan, solved[best], evaluations,
                                                 -kInf, critical ? bracket[best] : -1);
  BranchAndBound::end_status(*this, solved[best], -kInf);

  // Near ties: another minimum as close within the hysteresis. Distinct minima make pi a
  // set (degenerate); with a hint the tie goes to the one nearest to it.
  // Costs closer than a 1e-9 relative distance are one cost (e.g. a curve's coinciding ends).
  Real q2 = q.qa * q.qa + q.psi * q.psi;
  for (Real x : q.q) q2 += x * x;
  const Real floor = by_scalar(1e-18, 1e-10f) * (1.0 + q2);
  const Real best_cost = solved[best].p.cost;
  bool degenerate = false;
  int chosen = best;
  Real chosen_distance = has_hint ? tau_distance(solved[best].p.tau, tau_hint, T, periodic) : 0.0;
  // Branch hysteresis (hysteresis_cost): with a hint, a minimum within it of the best is
  // held if it lies nearer the hint; not a degenerate answer, a choice of branch.
  for (int k = 0; k < count; ++k) {
    if (k == best) continue;
    const bool tied = solved[k].p.cost <= best_cost + tie * best_cost + floor;
    if (!tied && solved[k].p.cost > best_cost + held) continue;
    if (tied && tau_distance(solved[k].p.tau, solved[best].p.tau, T, periodic) > 2.0 * h)
      degenerate = true;
    if (has_hint) {
      const Real d = tau_distance(solved[k].p.tau, tau_hint, T, periodic);
      if (d < chosen_distance) {
        chosen = k;
        chosen_distance = d;
      }
    }
  }

  ProjectionResult out = to_result(solved[chosen]);
  out.evaluations = evaluations;
  out.tau = place(*this, out.tau, tau_hint, has_hint);
  if (degenerate || too_slow(*this, solved[chosen].p)) out.status = ProjectionStatus::degenerate;
  if (!certified) out.status = ProjectionStatus::not_converged;
  return checked(*this, out, has_hint ? tau_hint : 0.0);
}

ProjectionResult Projector::project_after(const Vec7& z, Real tau_min) const noexcept {
  if (!z.allFinite() || std::isnan(tau_min)) return invalid(*this, tau_min);
  const Real T = trajectory_.duration();
  if (trajectory_.periodic() || !(tau_min > 0.0)) return project_global(z);
  tau_min = std::min(tau_min, T);

  // The local minima of the sampled cost after tau_min, its edge included, each polished
  // inside its two intervals cut at tau_min (an upper bound); then the branch-and-bound
  // over [tau_min, T] (as in project_global).
  const Table::Query q = Table::prepare(*this, z);
  const int N = table_size_;
  const Real h = spacing_;
  const int iterations = std::max(options_.max_iterations, kPolishIterations);
  int first = static_cast<int>(std::ceil(tau_min / h));
  first = std::min(std::max(first, 0), N - 1);
  Table::Scan scan;
  Real worst = kInf, prev2 = kInf, prev1 = kInf;  // costs of samples i - 2, i - 1
  Real buf[kBlock];
  for (int begin = first & ~1; begin < N; begin += kBlock) {  // even: aligned loads
    const int n = std::min(kBlock, N - begin);
    Table::block_costs<true>(*this, q, begin, n, buf);
    for (int k = 0; k < n; ++k) {
      // Sample i - 1 is a local minimum (the first sample's left neighbour is the edge).
      const int i = begin + k;
      if (i < first) continue;
      if (i - 1 >= first && prev1 < worst && prev1 <= prev2 && prev1 < buf[k])
        Table::insert(scan, prev1, i - 1, worst);
      prev2 = prev1;
      prev1 = buf[k];
    }
  }
  if (prev1 < worst && prev1 <= prev2) Table::insert(scan, prev1, N - 1, worst);

  int evaluations = 0;
  const auto polish_in = [&](Real tau, Real lo, Real hi) {
    const bool hi_end = hi >= T;
    Solve r = Refine::newton(*this, z, tau, lo, hi, true, hi_end, iterations);
    if (r.status == ProjectionStatus::clamped_start) r.status = ProjectionStatus::converged;
    Refine::check_knots(*this, z, lo, hi, r);
    evaluations += r.evaluations;
    return r;
  };
  // The edge's interval, searched from the edge and from inside (flat at a rest point).
  Solve best = polish_in(tau_min, tau_min, std::min(tau_min + h, T));
  {
    const Solve inside =
        polish_in(std::min<Real>(tau_min + 0.5 * h, T), tau_min, std::min(tau_min + h, T));
    if (inside.p.cost < best.p.cost) best = inside;
  }
  for (int k = 0; k < scan.count; ++k) {
    const Real tau = Table::sample_tau(*this, scan.cand[k].index);
    const Solve r = polish_in(tau, std::max(tau - h, tau_min), std::min(tau + h, T));
    if (r.p.cost < best.p.cost) best = r;
  }
  const bool certified = BranchAndBound::certify(*this, z, q, scan, best, evaluations, tau_min);
  BranchAndBound::end_status(*this, best, tau_min);

  ProjectionResult out = to_result(best);
  out.evaluations = evaluations;
  if (too_slow(*this, best.p)) out.status = ProjectionStatus::degenerate;
  if (!certified) out.status = ProjectionStatus::not_converged;
  return checked(*this, out, tau_min);
}

ProjectionResult Projector::project_warm(const Vec7& z, Real tau_prev) const noexcept {
  if (!z.allFinite() || !std::isfinite(tau_prev)) return invalid(*this, tau_prev);
  const bool periodic = trajectory_.periodic();
  const Real T = trajectory_.duration();
  Real tau0 = tau_prev;
  Real lo = tau0 - warm_window_, hi = tau0 + warm_window_;
  bool lo_end = false, hi_end = false;
  if (!periodic) {
    tau0 = std::min(std::max<Real>(tau0, 0.0), T);
    lo = tau0 - warm_window_;
    hi = tau0 + warm_window_;
    if (lo <= 0.0) {
      lo = 0.0;
      lo_end = true;
    }
    if (hi >= T) {
      hi = T;
      hi_end = true;
    }
  }
  Solve s = lo_end || hi_end ? Refine::newton<true>(*this, z, tau0, lo, hi, lo_end, hi_end,
                                                    options_.max_iterations, true)
                             : Refine::newton(*this, z, tau0, lo, hi, lo_end, hi_end,
                                              options_.max_iterations, true);
  // A clamp where the cost is flat at the end (g = 0: the maneuver at rest there, a take-off)
  // says nothing of the bracket's inside: Newton again from the bracket's best table sample
  // (a finite maneuver's bracket is a range of samples). Certified below like any other.
  const bool flat_clamp =
      (s.status == ProjectionStatus::clamped_start || s.status == ProjectionStatus::clamped_end) &&
      !(std::abs(s.p.g) > options_.gradient_tolerance * (1.0 + s.p.speed2));
  if (!periodic && flat_clamp) {
    const int first = std::max(static_cast<int>(std::ceil(lo / spacing_)), 0);
    const int last = hi >= T
                         ? table_size_ - 1
                         : std::min(static_cast<int>(std::floor(hi / spacing_)), table_size_ - 2);
    const Table::Query q = Table::prepare(*this, z);
    int seed = -1;
    Real seed_cost = kInf;
    Real buf[kBlock];
    for (int begin = first & ~1; begin <= last; begin += kBlock) {  // even: aligned loads
      const int n = std::min(kBlock, last + 1 - begin);
      if (yaw_coupled_)
        Table::block_costs<true>(*this, q, begin, n, buf);
      else
        Table::block_costs<false>(*this, q, begin, n, buf);
      for (int k = std::max(first - begin, 0); k < n; ++k)
        if (buf[k] < seed_cost) {
          seed_cost = buf[k];
          seed = begin + k;
        }
    }
    // A clamp that no sample of the bracket beats, or only the samples beside it (a rest
    // plateau, where Newton from them slides back into the end), is searched no further.
    const int clamp_sample = s.status == ProjectionStatus::clamped_start ? 0 : table_size_ - 1;
    if (seed >= 0 && std::abs(seed - clamp_sample) >= 2 &&
        seed_cost < s.p.cost * (1.0 - Table::tie_tolerance(*this))) {
      const Real from = std::min(std::max(Table::sample_tau(*this, seed), lo), hi);
      Solve again =
          Refine::newton(*this, z, from, lo, hi, lo_end, hi_end, options_.max_iterations, true);
      const int evaluations = s.evaluations + again.evaluations;
      if (again.status != ProjectionStatus::not_converged && again.p.cost < s.p.cost) s = again;
      s.evaluations = evaluations;
    }
  }
  // Pressed against an open edge of the bracket with the cost falling beyond it (a slow part
  // of the curve, where mocap noise moves pi by more than the window in one step): the
  // bracket moves on to the edge, at most kWarmShifts times. [lo, hi] is then the union
  // searched, which the checks below cover whole.
  Real at_lo = lo, at_hi = hi;  // the bracket Newton last searched
  bool at_lo_end = lo_end, at_hi_end = hi_end;
  for (int shift = 0; shift < kWarmShifts && s.status == ProjectionStatus::not_converged; ++shift) {
    const Real near = 0.25 * warm_window_;
    const bool past_lo = !at_lo_end && s.p.g > 0.0 && s.p.tau - at_lo <= near;
    const bool past_hi = !at_hi_end && s.p.g < 0.0 && at_hi - s.p.tau <= near;
    if (!past_lo && !past_hi) break;
    const Real from = s.p.tau;
    at_lo = from - warm_window_, at_hi = from + warm_window_;
    at_lo_end = at_hi_end = false;
    if (!periodic && at_lo <= 0.0) at_lo = 0.0, at_lo_end = true;
    if (!periodic && at_hi >= T) at_hi = T, at_hi_end = true;
    const int evaluations = s.evaluations;
    s = Refine::newton(*this, z, from, at_lo, at_hi, at_lo_end, at_hi_end, options_.max_iterations,
                       true);
    s.evaluations += evaluations;
    lo = std::min(lo, at_lo), hi = std::max(hi, at_hi);
  }
  bool accept = s.status != ProjectionStatus::not_converged;
  // A knot in the bracket, or within two table spacings of the answer beyond it: a one-sided
  // limit there is not a critical point, which the tubes do not cover (a jump beside the
  // answer can put a lower point just past the bracket's edge). Both sides are checked; one
  // that beats the answer sends it to global, and so does one off the answer's piece whose
  // cost falls into its piece (a lower minimum there).
  if (accept && !knots_.empty()) {
    const Real found = s.p.cost;
    bool descends = false;
    Real knots_lo = std::min<Real>(lo, s.p.tau - 2.0 * spacing_);
    Real knots_hi = std::max<Real>(hi, s.p.tau + 2.0 * spacing_);
    if (!periodic) {
      knots_lo = std::max<Real>(knots_lo, 0.0);
      knots_hi = std::min(knots_hi, T);
    }
    Refine::check_knots(*this, z, knots_lo, knots_hi, s, s.p.tau, &descends);
    if (s.p.cost < found || descends) accept = false;
  }
  const Point& p = s.p;
  const bool slow = too_slow(*this, p);
  // The yaw-wrap kink: where the yaw error can reach +-pi inside the bracket, the wrapped
  // cost has a second branch the tube does not cover.
  if (accept && std::abs(p.ey) + max_yaw_rate_ * (hi - lo) >= kPi) accept = false;
  // A strict minimum (a flat or concave point is not one), unless the curve stands still.
  if (accept && s.status == ProjectionStatus::converged && !slow &&
      !(p.H > kFlatHessian * (p.speed2 + std::abs(p.curvature))))
    accept = false;
  // Inside the local tube the strict local minimum is the global one: no far part of the
  // curve is as close and no second critical point lies on the near part (a check of the
  // table samples beside the answer adds nothing to it: tests/python/test_projection.py,
  // adversarial warm starts).
  // Outside it, the few far parts that limit the tube there are checked against z directly,
  // the branch hysteresis allowed (the global search with tau_prev as its hint keeps this
  // branch too while no other part is closer by hysteresis_cost).
  if (accept && !(p.cost <= Tube::far_cost_at(*this, p.tau)) &&
      !Tube::certify(*this, z, s, kWarmCompetitorCap, s.evaluations, options_.hysteresis_cost))
    accept = false;

  // A P that couples yaw with p, v makes the wrapped cost jump where the yaw error crosses
  // +-pi, which the local certificates above do not cover: confirm globally.
  if (accept && yaw_coupled_) {
    const ProjectionResult g = project_global(z, tau_prev);
    if (g.cost < p.cost * (1.0 - Table::tie_tolerance(*this))) accept = false;
  }
  if (!accept) {
    ProjectionResult out = project_global(z, tau_prev);
    out.evaluations += s.evaluations;
    // Keep the statuses a caller acts on; a plain success says where it came from.
    if (out.status == ProjectionStatus::converged)
      out.status = ProjectionStatus::fell_back_to_global;
    return checked(*this, out, tau_prev);
  }
  ProjectionResult out = to_result(s);
  if (slow) out.status = ProjectionStatus::degenerate;
  return checked(*this, out, tau_prev);
}

void Projector::project_sequence(const Real* Z, int n, bool warm, Real tau0, ProjectionResult* out,
                                 bool first_warm) const noexcept {
  if (Z == nullptr || out == nullptr || n <= 0) return;
  Real tau = tau0;
  bool have_tau = first_warm && std::isfinite(tau0);  // a valid answer to warm-start from
  for (int i = 0; i < n; ++i) {
    const Vec7 z = Eigen::Map<const Vec7>(Z + static_cast<std::size_t>(i) * 7);
    if (!warm) {
      out[i] = project_global(z, tau0);
      continue;
    }
    out[i] = have_tau ? project_warm(z, tau) : project_global(z, tau0);
    if (out[i].status != ProjectionStatus::invalid_input) {
      tau = out[i].tau;
      have_tau = true;
    }
  }
}

}  // namespace MANREG_ABI
}  // namespace manreg
