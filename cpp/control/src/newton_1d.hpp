// Safeguarded Newton on g(tau) = 0 in a bracket, for a cost whose half-derivative g and
// its derivative H an evaluator gives at any tau. Used by every projection mode.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>

#include "manreg/projection.hpp"
#include "manreg/real.hpp"

namespace manreg {
inline namespace MANREG_ABI {
namespace projection {

// A Hessian below this fraction of its terms is flat: no strict minimum.
inline constexpr Real kFlatHessian = by_scalar(1e-10, 1e-4f);

// Cost and its tau-derivatives at one tau.
struct Point {
  Real tau = 0.0;
  Real cost = 0.0;
  Real g = 0.0;          // d cost / d tau / 2 = -(e^T P z_d')
  Real H = 0.0;          // d g / d tau = z_d'^T P z_d' - e^T P z_d''
  Real speed2 = 0.0;     // ||z_d'||_P^2
  Real curvature = 0.0;  // e^T P z_d''
  Real ey = 0.0;         // wrap(e_psi)
  Real cp = 0.0;         // s b.e_pv: the yaw coupling of the split cost (0 without)
};

struct Solve {
  Point p;
  int iterations = 0;
  int evaluations = 0;
  ProjectionStatus status = ProjectionStatus::converged;
};

struct NewtonTolerances {
  Real tau = by_scalar(1e-10, 1e-5f);       // stop when the Newton step is below
  Real gradient = by_scalar(1e-13, 5e-5f);  // where flat, stop when |g| <= gradient (1 + speed2)
};

// What to do with a last Newton step whose predicted error is far below the tau tolerance.
enum class Extrapolation {
  none,          // evaluate it like any other
  taylor_model,  // accept it, cost and gradient from the Taylor model (a smooth cost)
  evaluated,     // accept it, cost and gradient from an evaluation there (a cost with jumps)
};

// Safeguarded Newton on g = 0 inside [lo, hi] starting at tau. evaluate(tau, Point&) fills
// a point. lo_end / hi_end: that edge is an end of a finite maneuver, where the KKT conditions
// may clamp. Unevaluated edges are a trust region: when Newton would leave it, step halfway
// toward the edge (or onto a curve end); once g has changed sign, bisect the bracket.
// extrapolation: accept a last Newton step when its predicted error, |dH/dtau| / (2 H) *
// step^2 with dH/dtau from the last two points, is far below the tau tolerance.
// kProbeEnds: try a curve end once Newton converges only linearly toward it (the warm search;
// an instance of its own, so the other searches' loop stays as it was).
template <bool kProbeEnds = false, class Evaluate>
inline Solve newton(const Evaluate& evaluate, const NewtonTolerances& tol, Real tau, Real lo,
                    Real hi, bool lo_end, bool hi_end, int max_iterations,
                    Extrapolation extrapolation = Extrapolation::none) noexcept {
  Solve out;
  evaluate(tau, out.p);
  out.evaluations = 1;
  bool have_lo = false, have_hi = false;
  Real last_tau = 0.0, last_H = 0.0;  // the point before out.p (evaluations >= 2)
  Real last_newton_step = 0.0;        // the last plain Newton step (0: none)
  // kProbeEnds: an end tried early (below), once per solve: where from, and the cost there.
  Real probed_from = 0.0, probed_cost = std::numeric_limits<Real>::infinity();
  bool probed = false, linear_before = false;  // linear_before: the last step shrank linearly
  for (;;) {
    Point& p = out.p;
    // KKT at the ends: the cost increases into the interval.
    const bool kkt_start = lo_end && p.tau <= lo && p.g >= 0.0;
    const bool kkt_end = hi_end && p.tau >= hi && p.g <= 0.0;
    if (kkt_start || kkt_end) {
      if (!kProbeEnds || !(p.cost > probed_cost)) {
        out.status = kkt_start ? ProjectionStatus::clamped_start : ProjectionStatus::clamped_end;
        break;
      }
      // The end tried early clamps but costs more than where Newton was: a minimum lies
      // between. Newton goes on from there (evaluated again: rare); later clamps stand.
      probed_cost = std::numeric_limits<Real>::infinity();
      last_tau = p.tau;
      last_H = p.H;
      evaluate(probed_from, out.p);
      ++out.evaluations;
      continue;
    }
    if (p.g > 0.0) {
      hi = p.tau;
      have_hi = true;
    } else if (p.g < 0.0) {
      lo = p.tau;
      have_lo = true;
    }
    // Converged when the Newton step is below the tolerance, or, where the cost is flat in
    // tau (the step says nothing), when the gradient is.
    const bool curved = p.H > kFlatHessian * (p.speed2 + std::abs(p.curvature));
    if ((curved && std::abs(p.g) <= tol.tau * p.H) ||
        (!curved && std::abs(p.g) <= tol.gradient * (1.0 + p.speed2))) {
      out.status = ProjectionStatus::converged;
      break;
    }
    if (out.iterations >= max_iterations) {
      out.status = ProjectionStatus::not_converged;
      break;
    }
    Real next = p.tau - p.g / p.H;
    bool toward_open_edge = false, to_end = false;
    if (p.H > 0.0 && next > lo && next < hi) {
      if (kProbeEnds) {
        // Linear convergence toward a curve end, two steps running (a minimum of
        // multiplicity above one there, as at a rest start, where g ~ tau^2 halves each step
        // and never meets the tolerance; a simple root's steps shrink quadratically): the end
        // is tried directly, once. Its KKT test clamps (unless the end costs more than here),
        // or it brackets the minimum.
        const Real step = next - p.tau;
        const bool linear =
            step * last_newton_step > 0.0 && std::abs(step) >= 0.4 * std::abs(last_newton_step);
        if (!probed && linear && linear_before &&
            (step < 0.0 ? lo_end && !have_lo : hi_end && !have_hi)) {
          next = step < 0.0 ? lo : hi;
          to_end = true;
          probed = true;
          probed_from = p.tau;
          probed_cost = p.cost;
          --out.iterations;  // a test of the end, not a step: Newton keeps its budget
        }
        linear_before = linear;
        last_newton_step = step;
      }
    } else {
      last_newton_step = 0.0;
      if (have_lo && have_hi) {
        next = 0.5 * (lo + hi);
      } else {
        const bool down = p.g > 0.0;  // the cost decreases toward smaller tau
        const Real edge = down ? lo : hi;
        to_end = down ? lo_end : hi_end;  // a curve end is tried directly (KKT)
        next = to_end ? edge : 0.5 * (p.tau + edge);
        toward_open_edge = !to_end;
      }
    }
    if (std::abs(next - p.tau) <= tol.tau && !(to_end && next != p.tau)) {
      // Pressed against an edge that was never bracketed: the minimum may lie beyond it.
      out.status = toward_open_edge ? ProjectionStatus::not_converged : ProjectionStatus::converged;
      break;
    }
    if (extrapolation != Extrapolation::none && out.evaluations >= 2 && !toward_open_edge &&
        !to_end && p.H > 0.0 && next > lo && next < hi && next == p.tau - p.g / p.H &&
        last_tau != p.tau) {
      const Real step = next - p.tau;
      // error = |dH| / (2 H) step^2 with dH = (H - last_H) / (tau - last_tau), compared
      // without dividing (two divisions off the dependent chain).
      const Real span = std::abs(p.tau - last_tau);
      if (std::abs(step) <= 1e-4 &&
          std::abs(p.H - last_H) * step * step <= 2e-2 * tol.tau * p.H * span) {
        ++out.iterations;
        out.status = ProjectionStatus::converged;
        if (extrapolation == Extrapolation::evaluated) {
          // The model does not see a jump between: the cost and gradient are evaluated.
          evaluate(next, out.p);
          ++out.evaluations;
          break;
        }
        // The Taylor model's cost and gradient equal an evaluation to rounding (its error,
        // |dH| step^3 / 3, is below 1e-2 tau_tolerance H step here).
        const Real dH = (p.H - last_H) / (p.tau - last_tau);
        p.cost = std::max<Real>(p.cost + p.g * step, 0.0);  // cost + 2 g step + H step^2
        p.g = 0.5 * dH * step * step;
        p.H += dH * step;
        p.tau = next;
        break;
      }
    }
    last_tau = p.tau;
    last_H = p.H;
    ++out.iterations;
    evaluate(next, out.p);
    ++out.evaluations;
  }
  return out;
}

}  // namespace projection
}  // namespace MANREG_ABI
}  // namespace manreg
