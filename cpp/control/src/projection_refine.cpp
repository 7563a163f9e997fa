// The one-sided limits at knots and the polish of a table candidate (projection_refine.hpp).
#include "projection_refine.hpp"

#include "manreg/real.hpp"
#include "projection_table.hpp"

namespace manreg {
inline namespace MANREG_ABI {
namespace projection {

void Refine::check_knots(const Projector& s, const Vec7& z, Real lo, Real hi, Solve& out,
                         Real answer, bool* descends) noexcept {
  if (s.knots_.empty() || !(hi >= lo)) return;
  const Real T = s.trajectory_.duration();
  const bool periodic = s.trajectory_.periodic();
  const Real base = periodic ? T * std::floor(lo / T) : 0.0;
  constexpr int kMaxSides = 16;
  Real side_at[kMaxSides], side_fall[kMaxSides];  // knot; g times the side's direction
  int side_dir[kMaxSides], sides = 0;
  Real piece_lo = -kInf, piece_hi = kInf;  // the knots around the answer
  for (int turn = 0; turn < (periodic ? 2 : 1); ++turn) {
    const Real shift = base + turn * T;
    auto k = std::lower_bound(s.knots_.begin(), s.knots_.end(), lo - shift);
    for (; k != s.knots_.end() && *k + shift <= hi; ++k) {
      for (int side = 0; side < 2; ++side) {
        if (side == 1 && *k == 0.0) continue;  // its left side is the one of T
        const Real tau = side == 0 ? *k : std::nextafter(*k, -kInf);
        Point p;
        evaluate(s, z, tau, p);
        p.tau = tau + shift;
        ++out.evaluations;
        if (descends != nullptr) {
          const Real at = *k + shift;
          if (side == 0 && at <= answer) piece_lo = std::max(piece_lo, at);
          if (side == 0 && at > answer) piece_hi = std::min(piece_hi, at);
          if (sides < kMaxSides) {
            side_at[sides] = at;
            side_dir[sides] = side == 0 ? 1 : -1;
            side_fall[sides] = p.g * side_dir[sides];
            ++sides;
          } else {
            *descends = true;
          }
        }
        if (p.cost < out.p.cost) {
          out.p = p;
          out.status = ProjectionStatus::converged;
        }
      }
    }
  }
  for (int i = 0; i < sides; ++i) {
    const bool own = side_dir[i] > 0 ? side_at[i] == piece_lo : side_at[i] == piece_hi;
    if (!own && side_fall[i] < 0.0) *descends = true;
  }
}

Solve Refine::polish(const Projector& s, const Vec7& z, int i) noexcept {
  const Real h = s.spacing_;
  const Real tau = Table::sample_tau(s, i);
  const int iterations = std::max(s.options_.max_iterations, kPolishIterations);
  if (s.trajectory_.periodic()) {
    Solve out = newton(s, z, tau, tau - h, tau + h, false, false, iterations);
    check_knots(s, z, tau - h, tau + h, out);
    return out;
  }
  const Real T = s.trajectory_.duration();
  const bool lo_end = i == 0, hi_end = i == s.table_size_ - 1;
  const Real lo = lo_end ? 0.0 : tau - h;
  const Real hi = hi_end ? T : std::min(tau + h, T);
  Solve out = newton(s, z, tau, lo, hi, lo_end, hi_end, iterations);
  check_knots(s, z, lo, hi, out);
  // The KKT test at an end is local: where the cost is flat (a maneuver that starts or
  // ends at rest has g = 0 there whatever z is) the end interval can hold a lower interior
  // minimum, so search it from inside as well.
  if (lo_end || hi_end) {
    const Real inside = 0.5 * (lo + hi);
    const Solve other = newton(s, z, inside, lo, hi, lo_end, hi_end, iterations);
    const int evaluations = out.evaluations + other.evaluations;
    if (other.p.cost < out.p.cost) out = other;
    out.evaluations = evaluations;
  }
  return out;
}

}  // namespace projection
}  // namespace MANREG_ABI
}  // namespace manreg
