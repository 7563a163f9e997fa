// The global search's certificate: a branch-and-bound over the table intervals with sound
// lower bounds of the cost on each (the yaw wrap and the knot jumps included).
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>

#include "manreg/projection.hpp"
#include "manreg/real.hpp"
#include "newton_1d.hpp"
#include "projection_table.hpp"

namespace manreg {
inline namespace MANREG_ABI {
namespace projection {

struct BranchAndBound {
  // A point of the curve as the bounds see it: cost = pv + (dy + cp)^2 with dy = s wrap(e_psi)
  // and cp = s b.e_pv, so that the cost on another 2 pi branch m of the yaw error is
  // pv + (dy + cp + m 2 pi s)^2.
  // An evaluated end also carries the cost's half-derivatives g and H (jet; a table sample
  // has none). No member initializers: node()'s stack of them stays uninitialized.
  struct End {
    Real tau, cost, dy, cp;
    Real g, H;
    bool jet;
  };

  static End sample_end(const Projector& s, const Table::Query& q, int i, Real tau) noexcept {
    const int N = s.table_size_;
    if (i >= N) i -= N;  // periodic: sample N is sample 0 at tau = T
    Real c = 0.0;
    for (int r = 0; r < 6; ++r) {
      const Real d = q.q[r] - Table::row(s, r)[i];
      c += d * d;
    }
    const Real dy = Table::wrap_scaled(q.psi - Table::row(s, 7)[i], kPi * s.yaw_scale_,
                                       2.0 * kPi * s.yaw_scale_);
    const Real cp = q.qa - Table::row(s, 6)[i];
    return End{tau, c + (dy + cp) * (dy + cp), dy, cp, 0.0, 0.0, false};
  }

  // Lower bound over u in [0, w] of the cost at e.tau + dir u (dir = +-1) on a smooth piece
  // without a yaw kink: cost = c + 2 dir g u + H u^2 + r with |r| <= D u^3 / 3, D bounding
  // |dH / dtau| = |3 z_d'.z_d'' - e.z_d'''| <= 3 L A + (|e| + L u) J, |e| = sqrt(c) at the
  // end. Tight where the curve stands still (g, H and D small: a rest plateau), where the
  // smooth bound's slack (the whole interval's L and A times w^2) is not.
  // A jump of z_d'' (their sum `jumps`; the state continuous) moves H by at most |e| times it.
  static Real taylor_bound(const End& e, Real dir, Real w, Real L, Real A, Real J,
                           Real jumps) noexcept {
    const Real reach = std::sqrt(e.cost) + L * w;  // bounds |e| across the node
    const Real D = (3.0 * L * A + reach * J) * (1.0 + by_scalar(1e-9, 1e-4f));
    const Real beta = 2.0 * dir * e.g;
    const Real alpha = e.H - D * w / 3.0 - reach * jumps;  // u^3 <= w u^2
    // The quadratic's minimum over [0, w], less the rounding of its terms.
    Real low = std::min<Real>(0.0, (beta + alpha * w) * w);
    if (alpha > 0.0) {
      const Real u = -beta / (2.0 * alpha);
      if (u > 0.0 && u < w) low = std::min<Real>(low, -beta * beta / (4.0 * alpha));
    }
    return e.cost + low - by_scalar(1e-12, 1e-4f) * (std::abs(beta) * w + std::abs(e.H) * w * w);
  }

  // The squared lattice distance (yaw modulo a turn of the whitened yaw axis): at most the
  // cost, and its square root obeys the triangle inequality.
  static Real lattice_cost(const Projector& s, const End& e) noexcept {
    if (!s.yaw_coupled_) return e.cost;
    const Real period = 2.0 * kPi * s.yaw_scale_;
    const Real y = e.dy + e.cp;
    const Real r = y - period * std::nearbyint(y / period);
    return e.cost - y * y + r * r;
  }

  // Lower bound of a smooth cost on an interval of width w from its end values: sqrt(cost) is
  // L-Lipschitz, and d^2 cost / dtau^2 <= 2 (L^2 + |e| A) with |e| <= (da + db + L w) / 2.
  static Real smooth_bound(Real ca, Real cb, Real w, Real L, Real A) noexcept {
    const Real da = std::sqrt(ca), db = std::sqrt(cb);
    const Real lip = std::max(0.0, 0.5 * (da + db - L * w));
    const Real e = 0.5 * (da + db + L * w);
    const Real quad = std::min(ca, cb) - 0.25 * (L * L + e * A) * w * w;
    return std::max(lip * lip, quad);
  }

  enum class Kink { none, possible, unresolved };

  // Can the yaw error reach +-pi (the wrap) inside [a, b]? Y bounds |d dy / dtau|.
  static Kink kink(const Projector& s, const End& a, const End& b, Real Y) noexcept {
    const Real half = kPi * s.yaw_scale_, reach = Y * (b.tau - a.tau);
    if (reach >= half) return Kink::unresolved;
    if (std::abs(a.dy) + reach >= half && std::abs(b.dy) + reach >= half) return Kink::possible;
    return Kink::none;
  }

  static Real node_bound(const Projector& s, const End& a, const End& b, int k, Kink kk) noexcept {
    const Real w = b.tau - a.tau;
    const Real L = s.interval_speed_[static_cast<std::size_t>(k)];
    const Real A = s.interval_accel_[static_cast<std::size_t>(k)];
    if (kk == Kink::none) return smooth_bound(a.cost, b.cost, w, L, A);
    if (kk == Kink::unresolved) return 0.0;
    // Each 2 pi branch of the yaw error is smooth; the wrapped cost is one of them at every
    // tau (b's yaw error continued from a's branch: it moves by less than pi here).
    const Real half = kPi * s.yaw_scale_, period = 2.0 * half;
    const Real pva = a.cost - (a.dy + a.cp) * (a.dy + a.cp);
    const Real pvb = b.cost - (b.dy + b.cp) * (b.dy + b.cp);
    const Real dyb = a.dy + Table::wrap_scaled(b.dy - a.dy, half, period);
    Real out = kInf;
    for (int m = -1; m <= 1; ++m) {
      const Real ya = a.dy + a.cp + m * period, yb = dyb + b.cp + m * period;
      out = std::min(out, smooth_bound(std::max<Real>(pva, 0.0) + ya * ya,
                                       std::max<Real>(pvb, 0.0) + yb * yb, w, L, A));
    }
    return out;
  }

  // The cost is convex on [a, b] (no kink there): d^2 cost / dtau^2 / 2 >= v_min^2 - |e| A.
  static bool convex(const Projector& s, const End& a, const End& b, int k) noexcept {
    const Real w = b.tau - a.tau;
    const Real L = s.interval_speed_[static_cast<std::size_t>(k)];
    const Real A = s.interval_accel_[static_cast<std::size_t>(k)];
    const Real v = s.interval_min_speed_[static_cast<std::size_t>(k)];
    const Real e = 0.5 * (std::sqrt(a.cost) + std::sqrt(b.cost) + L * w);
    return e * A < v * v * (1.0 - by_scalar(1e-9, 1e-4f));
  }

  struct Search;  // the search's state (branch_and_bound.cpp)

  // Branch-and-bound over the table intervals: afterwards no point of [floor, T] costs less
  // than best - (rel best + abs) unless the evaluation cap was hit (returns false).
  // polished: the table sample whose bracket [tau_i - h, tau_i + h] Newton searched to best
  // (a converged critical point), or -1.
  static bool certify(const Projector& s, const Vec7& z, const Table::Query& q,
                      const Table::Scan& scan, Solve& best, int& evaluations, Real floor = -kInf,
                      int polished = -1) noexcept;

  // Tube::certify's check of the warm answer against the table blocks of the first `count`
  // runs [runs[0], runs[1]), [runs[2], runs[3]), ...: each run first by the capsules of its
  // aligned spans of blocks (a block whose capsule may be near: its own bounds, as the
  // search above, less the window of answer, Tube::window, where it is known to be the
  // minimum), with at most cap evaluations. True (certified) when no point there costs less
  // than answer - (rel answer + abs) - slack; false when the cap was hit or such a point may
  // be there (slack >= 0: the branch hysteresis of a warm answer).
  static bool certify_blocks(const Projector& s, const Vec7& z, const Table::Query& q,
                             const Solve& answer, int& evaluations,
                             const std::array<std::uint16_t, 2 * kCompetitorRuns>& runs, int count,
                             int cap, Real slack = 0.0) noexcept;

  // May the capsule of span n of level l (blocks [n 2^l, (n + 1) 2^l), the projector's
  // capsule_radius_) hold a point of the curve closer to the query than reach (P without yaw
  // coupling)? False only if every curve point of the span is at least reach away.
  static bool capsule_near(const Projector& s, const Table::Query& q, int l, int n,
                           Real reach) noexcept;
  // The same for the spans (l[0], n[0]) and (l[1], n[1]) at once (SSE2 lanes where the
  // table has them).
  static void capsules_near(const Projector& s, const Table::Query& q, const int* l, const int* n,
                            Real reach, bool* near) noexcept;

  // The status of a point the branch-and-bound found: at an end of a finite maneuver its
  // clamp (floor: project_after's edge, which is not an end), inside it converged.
  static void end_status(const Projector& s, Solve& r, Real floor) noexcept {
    if (r.status != ProjectionStatus::converged || s.trajectory_.periodic()) return;
    if (r.p.tau >= s.trajectory_.duration() && r.p.g <= 0.0)
      r.status = ProjectionStatus::clamped_end;
    else if (r.p.tau <= 0.0 && floor <= 0.0 && r.p.g >= 0.0)
      r.status = ProjectionStatus::clamped_start;
  }
};

}  // namespace projection
}  // namespace MANREG_ABI
}  // namespace manreg
