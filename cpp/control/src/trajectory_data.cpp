// Trajectories from data: Crazyswarm polynomial files (CSV) and splines through samples.
#include "manreg/trajectory.hpp"

#include <Eigen/Dense>
#include <Eigen/Sparse>
#include <Eigen/SparseLU>
#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "manreg/real.hpp"
#include "trajectory_internal.hpp"

namespace manreg {
inline namespace MANREG_ABI {

using namespace trajectory_internal;

// ---------------------------------------------------------------- Crazyswarm CSV

namespace {

// Bytes: a Crazyswarm file of a million pieces (a few hundred times the largest known) fits.
constexpr std::uintmax_t kMaxCsvBytes = std::uintmax_t{256} << 20;

void require_gap(const std::string& w, Real max_gap) {
  if (std::isnan(max_gap) || max_gap < 0.0)
    fail(w, "max_gap = " + num(max_gap) + ": must be >= 0 (inf: no check)");
}

Trajectory parse_crazyswarm(const std::string& text, const std::string& source, const Vec3& offset,
                            Real max_gap, const std::string& w) {
  auto where = [&](int line) { return source + ":" + std::to_string(line); };
  std::vector<Real> durations;
  std::vector<Real> coefficients;
  std::istringstream in(text);
  std::string line;
  int line_number = 0;
  bool header_seen = false;
  std::vector<Real> row;
  row.reserve(40);
  std::vector<int> piece_lines;
  while (std::getline(in, line)) {
    ++line_number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const std::size_t hash = line.find('#');
    if (hash != std::string::npos) line.erase(hash);
    if (line.find_first_not_of(" \t") == std::string::npos) continue;

    // Split on commas; trailing empty fields (a trailing comma) are tolerated.
    std::vector<std::string> fields;
    std::size_t pos = 0;
    while (true) {
      const std::size_t comma = line.find(',', pos);
      const std::size_t count = comma == std::string::npos ? std::string::npos : comma - pos;
      const std::string f = line.substr(pos, count);
      const std::size_t b = f.find_first_not_of(" \t");
      const std::size_t e = f.find_last_not_of(" \t");
      fields.push_back(b == std::string::npos ? std::string() : f.substr(b, e - b + 1));
      if (comma == std::string::npos) break;
      pos = comma + 1;
    }
    while (!fields.empty() && fields.back().empty()) fields.pop_back();

    row.clear();
    bool numeric = true;
    std::string bad;
    for (const std::string& f : fields) {
      Real x = 0.0;
      const char* first = f.data();
      const char* last = f.data() + f.size();
      if (!f.empty() && *first == '+') ++first;
      const auto r = std::from_chars(first, last, x);
      if (f.empty() || r.ec != std::errc() || r.ptr != last) {
        numeric = false;
        bad = f;
        break;
      }
      row.push_back(x);
    }
    if (!numeric) {
      if (!header_seen && durations.empty()) {  // the header row
        header_seen = true;
        continue;
      }
      fail(w, where(line_number) + ": non-numeric token '" + bad + "'");
    }
    header_seen = true;
    if (row.size() != 33)
      fail(w, where(line_number) + ": line " + std::to_string(line_number) + " has " +
                  std::to_string(row.size()) +
                  " numbers, expected 33 (duration + 4 x 8 coefficients)");
    for (std::size_t i = 0; i < row.size(); ++i)
      if (!std::isfinite(row[i]))
        fail(w, where(line_number) + ": value " + std::to_string(i + 1) + " is not finite");
    if (!(row[0] > 0.0))
      fail(w, where(line_number) + ": duration must be positive, got " + num(row[0]));
    durations.push_back(row[0]);
    piece_lines.push_back(line_number);
    const std::size_t base = coefficients.size();
    coefficients.resize(base + kCh * kC, 0.0);
    // z-up (x forward, y left, z up) to NED: x, -y, -z, -yaw.
    const Real sign[4] = {1.0, -1.0, -1.0, -1.0};
    for (int ch = 0; ch < 4; ++ch)
      for (int k = 0; k < 8; ++k) coefficients[base + ch * kC + k] = sign[ch] * row[1 + ch * 8 + k];
    for (int ch = 0; ch < 3; ++ch) coefficients[base + ch * kC] += offset(ch);
    check_piece(w, where(line_number), coefficients.data() + base, row[0]);
  }
  if (durations.empty()) fail(w, source + ": no trajectory pieces found");
  // Each piece must start where the previous one ended (files round to 1e-5 m or so):
  // across a jump no controller can follow, and the projection stays before it.
  for (std::size_t i = 0; i + 1 < durations.size(); ++i) {
    Vec3 end, start;
    for (int ch = 0; ch < 3; ++ch) {
      const Real* c = coefficients.data() + i * kCh * kC + ch * kC;
      Real x = 0.0;
      for (int k = kC - 1; k >= 0; --k) x = x * durations[i] + c[k];
      end(ch) = x;
      start(ch) = coefficients[(i + 1) * kCh * kC + ch * kC];
    }
    const Real gap = (start - end).norm();
    if (gap > max_gap) {
      std::ostringstream g;
      g.precision(3);
      g << gap;
      fail(w, where(piece_lines[i + 1]) + ": piece " + std::to_string(i + 2) + " starts " +
                  g.str() + " m from where piece " + std::to_string(i + 1) +
                  " ends (a jump in position; max_gap = " + num(max_gap) +
                  " m, raise it to load the file anyway)");
    }
  }
  return Trajectory::piecewise_polynomial(durations, coefficients, false);
}

}  // namespace

Trajectory Trajectory::from_crazyswarm_csv(const std::string& path, const Vec3& offset_ned,
                                           Real max_gap) {
  require_finite("from_crazyswarm_csv", "offset_ned", offset_ned);
  require_gap("from_crazyswarm_csv", max_gap);
  const std::string w = "from_crazyswarm_csv";
  // Only a regular file of bounded size: a FIFO would block, /dev/zero never ends.
  std::error_code error;
  const auto status = std::filesystem::status(path, error);
  if (error || !std::filesystem::exists(status))
    fail(w, "cannot open file '" + path + "'" + (error ? ": " + error.message() : ""));
  if (std::filesystem::is_directory(status)) fail(w, "'" + path + "' is a directory, not a file");
  if (!std::filesystem::is_regular_file(status))
    fail(w, "'" + path + "' is not a regular file (a FIFO, socket or device is not read)");
  const auto size = std::filesystem::file_size(path, error);
  if (error) fail(w, "cannot read the size of '" + path + "': " + error.message());
  if (size > kMaxCsvBytes)
    fail(w, "'" + path + "' has " + std::to_string(size) + " bytes, more than the " +
                std::to_string(kMaxCsvBytes) + " a trajectory file may have");
  std::ifstream file(path, std::ios::binary);
  if (!file) fail(w, "cannot open file '" + path + "'");
  std::string text(static_cast<std::size_t>(size), '\0');
  file.read(text.data(), static_cast<std::streamsize>(size));
  text.resize(static_cast<std::size_t>(file.gcount()));
  return parse_crazyswarm(text, path, offset_ned, max_gap, w);
}

Trajectory Trajectory::from_crazyswarm_text(const std::string& text, const Vec3& offset_ned,
                                            Real max_gap) {
  require_finite("from_crazyswarm_text", "offset_ned", offset_ned);
  require_gap("from_crazyswarm_text", max_gap);
  return parse_crazyswarm(text, "<text>", offset_ned, max_gap, "from_crazyswarm_text");
}

// ---------------------------------------------------------------- sampled spline

namespace {

constexpr int kSplineDegree = 5;

// Nonzero B-spline basis functions of degree p on interval `span` (knots[span] <= x <
// knots[span+1]) and their derivatives up to n: ders[k][j] is the k-th derivative of
// B_{span-p+j}. The NURBS Book, algorithm A2.3.
void basis_derivatives(const std::vector<Real>& knots, int span, Real x, int n,
                       Real ders[kSplineDegree + 1][kSplineDegree + 1]) {
  constexpr int p = kSplineDegree;
  Real ndu[p + 1][p + 1];
  Real left[p + 1], right[p + 1];
  ndu[0][0] = 1.0;
  for (int j = 1; j <= p; ++j) {
    left[j] = x - knots[span + 1 - j];
    right[j] = knots[span + j] - x;
    Real saved = 0.0;
    for (int r = 0; r < j; ++r) {
      ndu[j][r] = right[r + 1] + left[j - r];
      const Real temp = ndu[r][j - 1] / ndu[j][r];
      ndu[r][j] = saved + right[r + 1] * temp;
      saved = left[j - r] * temp;
    }
    ndu[j][j] = saved;
  }
  for (int j = 0; j <= p; ++j) ders[0][j] = ndu[j][p];
  Real a[2][p + 1];
  for (int r = 0; r <= p; ++r) {
    int s1 = 0, s2 = 1;
    a[0][0] = 1.0;
    for (int k = 1; k <= n; ++k) {
      Real d = 0.0;
      const int rk = r - k, pk = p - k;
      if (r >= k) {
        a[s2][0] = a[s1][0] / ndu[pk + 1][rk];
        d = a[s2][0] * ndu[rk][pk];
      }
      const int j1 = rk >= -1 ? 1 : -rk;
      const int j2 = (r - 1 <= pk) ? k - 1 : p - r;
      for (int j = j1; j <= j2; ++j) {
        a[s2][j] = (a[s1][j] - a[s1][j - 1]) / ndu[pk + 1][rk + j];
        d += a[s2][j] * ndu[rk + j][pk];
      }
      if (r <= pk) {
        a[s2][k] = -a[s1][k - 1] / ndu[pk + 1][r];
        d += a[s2][k] * ndu[r][pk];
      }
      ders[k][r] = d;
      std::swap(s1, s2);
    }
  }
  Real factor = p;
  for (int k = 1; k <= n; ++k) {
    for (int j = 0; j <= p; ++j) ders[k][j] *= factor;
    factor *= (p - k);
  }
  for (int k = n + 1; k <= p; ++k)
    for (int j = 0; j <= p; ++j) ders[k][j] = 0.0;
}

// The span index for x in [knots[p], knots[m - p - 1]]; the last span holds the right end.
int find_span(const std::vector<Real>& knots, int n_basis, Real x) {
  constexpr int p = kSplineDegree;
  if (x >= knots[n_basis]) return n_basis - 1;
  const auto it = std::upper_bound(knots.begin() + p, knots.begin() + n_basis + 1, x);
  return static_cast<int>(it - knots.begin()) - 1;
}

}  // namespace

Trajectory Trajectory::from_samples(const std::vector<Real>& times,
                                    const std::vector<Vec3>& positions,
                                    const std::vector<Real>& yaw) {
  const std::string w = "from_samples";
  constexpr int p = kSplineDegree;
  const int n = static_cast<int>(times.size());
  if (n < p + 1) fail(w, "times needs at least 6 samples, got " + std::to_string(n));
  if (positions.size() != times.size())
    fail(w, "positions has " + std::to_string(positions.size()) + " samples, times has " +
                std::to_string(n));
  if (!yaw.empty() && yaw.size() != times.size())
    fail(w, "yaw has " + std::to_string(yaw.size()) + " samples, times has " + std::to_string(n) +
                " (give none or one per time)");
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(times[i]))
      fail(w, "times[" + std::to_string(i) + "] must be finite, got " + num(times[i]));
    if (i > 0 && !(times[i] > times[i - 1]))
      fail(w, "times must be strictly increasing, but times[" + std::to_string(i) +
                  "] = " + num(times[i]) + " <= times[" + std::to_string(i - 1) +
                  "] = " + num(times[i - 1]));
    if (!positions[i].allFinite()) fail(w, "positions[" + std::to_string(i) + "] must be finite");
    if (!yaw.empty() && !std::isfinite(yaw[i]))
      fail(w, "yaw[" + std::to_string(i) + "] must be finite, got " + num(yaw[i]));
  }
  // Local time from the first sample keeps the numbers well scaled.
  std::vector<Real> t(n);
  for (int i = 0; i < n; ++i) t[i] = times[i] - times[0];

  // Not-a-knot (odd degree): interior knots at the samples except the two next to each end.
  std::vector<Real> knots;
  knots.reserve(n + p + 1);
  for (int i = 0; i <= p; ++i) knots.push_back(t[0]);
  for (int i = (p + 1) / 2; i <= n - 1 - (p + 1) / 2; ++i) knots.push_back(t[i]);
  for (int i = 0; i <= p; ++i) knots.push_back(t[n - 1]);
  // knots.size() == n + p + 1: n basis functions.

  // Interpolation matrix B_j(t_i): at most p + 1 nonzeros per row, banded.
  std::vector<Eigen::Triplet<Real>> entries;
  entries.reserve(static_cast<std::size_t>(n) * (p + 1));
  Real ders[p + 1][p + 1];
  for (int i = 0; i < n; ++i) {
    const int span = find_span(knots, n, t[i]);
    basis_derivatives(knots, span, t[i], 0, ders);
    for (int j = 0; j <= p; ++j)
      if (ders[0][j] != 0.0) entries.emplace_back(i, span - p + j, ders[0][j]);
  }
  Eigen::SparseMatrix<Real> B(n, n);
  B.setFromTriplets(entries.begin(), entries.end());
  B.makeCompressed();
  Eigen::SparseLU<Eigen::SparseMatrix<Real>> lu;
  lu.compute(B);
  if (lu.info() != Eigen::Success) fail(w, "the interpolation system is singular");

  // Right-hand sides: x, y, z and unwrapped yaw.
  Eigen::Matrix<Real, Eigen::Dynamic, Eigen::Dynamic> rhs(n, kCh);
  Real unwrapped = yaw.empty() ? 0.0 : yaw[0];
  for (int i = 0; i < n; ++i) {
    rhs.block<1, 3>(i, 0) = positions[i].transpose();
    if (!yaw.empty() && i > 0) unwrapped += wrap_angle(yaw[i] - yaw[i - 1]);
    rhs(i, 3) = unwrapped;
  }
  const Eigen::Matrix<Real, Eigen::Dynamic, Eigen::Dynamic> control = lu.solve(rhs);
  if (lu.info() != Eigen::Success || !control.allFinite())
    fail(w, "the interpolation system could not be solved (samples too unevenly spaced?)");

  // Each knot interval becomes a piece: Taylor coefficients at its left end.
  PieceList list;
  for (int span = p; span < n; ++span) {
    const Real a = knots[span], b = knots[span + 1];
    if (!(b > a)) continue;
    basis_derivatives(knots, span, a, p, ders);
    Real* piece = list.add(b - a);
    Real factorial = 1.0;
    for (int k = 0; k <= p; ++k) {
      for (int ch = 0; ch < kCh; ++ch) {
        Real d = 0.0;
        for (int j = 0; j <= p; ++j) d += ders[k][j] * control(span - p + j, ch);
        piece[ch * kC + k] = d / factorial;
      }
      factorial *= (k + 1);
    }
  }
  return piecewise_polynomial(list.durations, list.coefficients, false);
}

}  // namespace MANREG_ABI
}  // namespace manreg
