// The exact cost along the curve at one tau (no table), the Newton refinement of a bracket
// with it, the one-sided limits at knots, and the polish of a table candidate.
#pragma once

#include <algorithm>
#include <cmath>

#include "manreg/projection.hpp"
#include "manreg/real.hpp"
#include "newton_1d.hpp"

namespace manreg {
inline namespace MANREG_ABI {
namespace projection {

struct Refine {
  static void evaluate(const Projector& s, const Vec7& z, Real tau, Point& p) noexcept {
    StateJet jet;
    s.trajectory_.evaluate_state(tau, jet);
    p.tau = tau;
    if (s.axis_blocks_) {
      // P couples only p_i with v_i: three 2 x 2 blocks and the yaw weight, in scalars.
      const Real ey = wrap_angle(z(zi::psi) - jet.z(zi::psi));
      const Real wy = s.block_yy_;
      Real cost = wy * ey * ey, g = wy * ey * jet.dz(6), speed2 = wy * jet.dz(6) * jet.dz(6);
      Real curvature = wy * ey * jet.ddz(6);
      for (int a = 0; a < 3; ++a) {
        const int v = a + 3;
        const Real pp = s.block_pp_[a], pv = s.block_pv_[a], vv = s.block_vv_[a];
        const Real ea = z(a) - jet.z(a), ev = z(v) - jet.z(v);
        const Real da = jet.dz(a), dv = jet.dz(v);
        const Real Pea = pp * ea + pv * ev, Pev = pv * ea + vv * ev;
        cost += Pea * ea + Pev * ev;
        g += Pea * da + Pev * dv;
        speed2 += (pp * da + pv * dv) * da + (pv * da + vv * dv) * dv;
        curvature += Pea * jet.ddz(a) + Pev * jet.ddz(v);
      }
      p.cost = std::max<Real>(cost, 0.0);
      p.ey = ey;
      p.cp = 0.0;
      p.g = -g;
      p.speed2 = std::max<Real>(speed2, 0.0);
      p.curvature = curvature;
    } else {
      Vec7 e = z - jet.z;
      e(zi::psi) = wrap_angle(e(zi::psi));
      const Vec7 Pe = s.P_ * e;
      p.cost = std::max<Real>(e.dot(Pe), 0.0);
      p.ey = e(zi::psi);
      p.cp = s.yaw_coupled_ ? s.yaw_coupling_.dot(e.head<6>()) : 0.0;
      p.g = -Pe.dot(jet.dz);
      p.speed2 = std::max<Real>(jet.dz.dot(s.P_ * jet.dz), 0.0);
      p.curvature = Pe.dot(jet.ddz);
    }
    p.H = p.speed2 - p.curvature;
  }

  // Newton (newton_1d.hpp) on the exact cost, with the options' tolerances. extrapolate:
  // accept a last step of negligible predicted error; without knots the cost and gradient
  // then come from the Taylor model (equal to an evaluation to rounding), with knots from an
  // evaluation there.
  // kProbeEnds: try a curve end of the bracket when Newton converges only linearly toward it
  // (newton_1d.hpp; the warm search, whose bracket may touch an end at rest).
  template <bool kProbeEnds = false>
  static Solve newton(const Projector& s, const Vec7& z, Real tau, Real lo, Real hi, bool lo_end,
                      bool hi_end, int max_iterations, bool extrapolate = false) noexcept {
    const Extrapolation how = !extrapolate       ? Extrapolation::none
                              : s.knots_.empty() ? Extrapolation::taylor_model
                                                 : Extrapolation::evaluated;
    return projection::newton<kProbeEnds>(
        [&](Real tau_i, Point& p) { evaluate(s, z, tau_i, p); },
        NewtonTolerances{s.options_.tau_tolerance, s.options_.gradient_tolerance}, tau, lo, hi,
        lo_end, hi_end, max_iterations, how);
  }

  // Both one-sided limits at each piece boundary inside [lo, hi]: keep the best point.
  // Periodic curves are evaluated in [0, T] (the one-ulp side of a knot would not survive
  // the modulo) and answered in unwrapped time.
  // descends (optional): set when a one-sided limit off the piece of `answer` (unwrapped
  // time) has its cost falling into its own piece: a jump can leave a lower minimum inside
  // that piece while its limit costs more than the answer.
  static void check_knots(const Projector& s, const Vec7& z, Real lo, Real hi, Solve& out,
                          Real answer = 0.0, bool* descends = nullptr) noexcept;

  // Newton from table sample i inside its neighbours, which bracket a minimum.
  static Solve polish(const Projector& s, const Vec7& z, int i) noexcept;
};

}  // namespace projection
}  // namespace MANREG_ABI
}  // namespace manreg
