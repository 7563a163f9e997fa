// Trajectories from a buffer of Crazyswarm rows (the C API's and a flight stack's input):
// z-up to NED, the offset, the gap check, then piecewise_polynomial. No streams, no file I/O.
#include <cmath>
#include <optional>
#include <vector>

#include "manreg/real.hpp"
#include "manreg/trajectory.hpp"
#include "trajectory_internal.hpp"

namespace manreg {
inline namespace MANREG_ABI {

using namespace trajectory_internal;

std::optional<Trajectory> Trajectory::try_from_crazyswarm_rows(const double* rows,
                                                               std::size_t row_count,
                                                               const Vec3& offset_ned, Real max_gap,
                                                               ConfigError& e) {
  using detail::Digits;
  constexpr int kRow = kCrazyswarmRow;
  detail::Message m;
  e = {};
  if (row_count == 0) {
    e = detail::error_text("row_count", 0.0, m << "row_count = 0: no pieces");
    return std::nullopt;
  }
  if (!rows) {
    e = detail::error_text("rows", 0.0, m << "rows = NULL: no trajectory",
                           ErrorCode::null_argument);
    return std::nullopt;
  }
  for (int i = 0; i < 3; ++i)
    if (!std::isfinite(offset_ned[i])) {
      m << "offset_ned[" << i << ']';
      e = detail::error(m.view(), offset_ned[i], "must be finite");
      return std::nullopt;
    }
  if (!(max_gap >= 0.0)) {
    e = detail::error("max_gap", max_gap, "must be non-negative");
    return std::nullopt;
  }
  std::vector<Real> durations(row_count);
  std::vector<Real> coefficients(row_count * kCh * kC, 0.0);
  const Real sign[kCh] = {1.0, -1.0, -1.0, -1.0};  // z-up to NED: x, -y, -z, -yaw
  for (std::size_t i = 0; i < row_count; ++i) {
    const double* row = rows + i * kRow;
    for (int k = 0; k < kRow; ++k)  // finite as a Real too (1e300 is not a float)
      if (!std::isfinite(static_cast<Real>(row[k]))) {
        m << "rows[" << i << "][" << k << ']';
        e = detail::error(m.view(), row[k], "must be finite");
        return std::nullopt;
      }
    if (!(row[0] > 0.0)) {
      m << "rows[" << i << "][0] (duration) = " << Digits{row[0], 17} << ": must be positive";
      e = detail::error_text("duration", row[0], m);
      return std::nullopt;
    }
    durations[i] = static_cast<Real>(row[0]);
    Real* c = coefficients.data() + i * kCh * kC;
    for (int ch = 0; ch < kCh; ++ch)
      for (int k = 0; k < 8; ++k)
        c[ch * kC + k] = sign[ch] * static_cast<Real>(row[1 + ch * 8 + k]);
    for (int ch = 0; ch < 3; ++ch) c[ch * kC] += offset_ned[ch];
  }
  // Each piece must start where the previous one ended (across a jump no controller can follow).
  for (std::size_t i = 0; i + 1 < row_count; ++i) {
    Real gap2 = 0.0;
    for (int ch = 0; ch < 3; ++ch) {
      const Real* c = coefficients.data() + i * kCh * kC + ch * kC;
      Real end = 0.0;
      for (int k = kC - 1; k >= 0; --k) end = end * durations[i] + c[k];
      const Real d = coefficients[(i + 1) * kCh * kC + ch * kC] - end;
      gap2 += d * d;
    }
    const Real gap = std::sqrt(gap2);
    if (gap > max_gap) {
      m << "rows[" << i + 1 << "] starts " << Digits{gap, 3} << " m from where rows[" << i
        << "] ends: above max_gap = " << max_gap << " m";
      e = detail::error_text("gap", gap, m);
      return std::nullopt;
    }
  }
  return try_piecewise_polynomial(durations, coefficients, false, e);
}

Trajectory Trajectory::from_crazyswarm_rows(const double* rows, std::size_t row_count,
                                            const Vec3& offset_ned, Real max_gap) {
  ConfigError e;
  std::optional<Trajectory> t = try_from_crazyswarm_rows(rows, row_count, offset_ned, max_gap, e);
  detail::raise_if(e);
  return std::move(*t);
}

}  // namespace MANREG_ABI
}  // namespace manreg
