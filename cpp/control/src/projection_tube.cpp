// The uniqueness tube's build (the certificate itself: projection_tube.hpp).
#include "projection_tube.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

#include "branch_and_bound.hpp"
#include "manreg/real.hpp"
#include "projection_table.hpp"

namespace manreg {
inline namespace MANREG_ABI {
namespace projection {

Real far_bottleneck2(const TubeGrid& grid) {
  const int M = grid.M;
  const bool periodic = grid.periodic;
  const Real yaw_scale = grid.yaw_scale;
  const Real total_turning = grid.total_turning, period_yaw = grid.period_yaw;
  const int stride = grid.stride;
  const std::vector<Real>& cum = grid.cum;
  const std::vector<Real>& cum_yaw = grid.cum_yaw;
  // Each pair (m, j) once: the smallest over the grid is the smallest over the pairs.
  Real bottleneck2 = kInf;
  const Real quarter = 0.5 * kPi;
  const Real lap = 2.0 * kPi * yaw_scale;
  const long period_turns = periodic ? std::lround(period_yaw / (2.0 * kPi)) : 0;
  for (int m = 0; m < M; ++m) {
    const Real base = cum[static_cast<std::size_t>(m)];
    const Real base_yaw = cum_yaw[static_cast<std::size_t>(m)];
    const Real* c[8];
    Real a[8];
    for (int r = 0; r < 8; ++r) {
      c[r] = grid.row(r);
      a[r] = c[r][static_cast<std::size_t>(m) * stride];
    }
    for (int j = m + 1; j < M; ++j) {
      const std::size_t i = static_cast<std::size_t>(j) * stride;
      Real d2 = 0.0;
      for (int r = 0; r < 6; ++r) {
        const Real d = c[r][i] - a[r];
        d2 += d * d;
      }
      // Whitened yaw difference along the forward path; its nearest turn k0 of the yaw circle.
      const Real dyaw = cum_yaw[static_cast<std::size_t>(j)] - base_yaw;
      const Real y = yaw_scale * dyaw + (c[6][i] - a[6]);
      const Real x = y / lap;
      const long k0 = static_cast<long>(x + (x >= 0.0 ? 0.5 : -0.5));
      const Real rest = y - static_cast<Real>(k0) * lap;  // |rest| <= lap / 2
      const long k1 = k0 + (rest > 0.0 ? 1 : -1);         // the next nearest turn

      const Real turn = cum[static_cast<std::size_t>(j)] - base;
      const bool near_forward = turn <= quarter && std::abs(dyaw) <= kPi;
      const bool near_backward =
          periodic && total_turning - turn <= quarter && std::abs(dyaw - period_yaw) <= kPi;
      auto taken = [&](long k) {
        return (near_forward && k == 0) || (near_backward && k == period_turns);
      };
      if (!taken(k0) || !taken(k1)) {
        const Real dy = !taken(k0) ? std::abs(rest) : lap - std::abs(rest);
        bottleneck2 = std::min(bottleneck2, d2 + dy * dy);
      }
    }
  }
  return bottleneck2;
}

namespace {

// Sample j as a competitor of grid sample m: for the two nearest turns of the yaw circle,
// f = D.u_j (its sign followed along the curve: where it changes between two samples the
// hyperplanes meet arbitrarily close to c_m, and only |D| / 2 is left) and q = |D|^2 / 4.
struct Competitor {
  long ks[2];
  Real f[2], q[2];
  Real denom;  // 1 - cos^2 of the tangents' angle (1 where m is free)
  bool free;
};

// The tube's terms at grid sample m.
class TubeRow {
 public:
  TubeRow(const TubeGrid& grid, int m) : g_(grid), m_(m) {
    for (int r = 0; r < 8; ++r) {
      c_[r] = g_.row(r);
      a_[r] = c_[r][static_cast<std::size_t>(m) * g_.stride];
    }
  }

  Competitor at(int j) const {
    const Real lap = 2.0 * kPi * g_.yaw_scale;
    // A periodic curve reaches the samples before m past its end.
    const bool wrapped = g_.periodic && j < m_;
    const Real dyaw = g_.cum_yaw[static_cast<std::size_t>(j)] -
                      g_.cum_yaw[static_cast<std::size_t>(m_)] + (wrapped ? g_.period_yaw : 0.0);
    const Vec7& uj = g_.unit[static_cast<std::size_t>(j)];
    Competitor out;
    out.free = g_.free_point[static_cast<std::size_t>(j)] != 0;
    const std::size_t i = static_cast<std::size_t>(j) * g_.stride;
    Real d2 = 0.0, cj = 0.0;
    for (int r = 0; r < 6; ++r) {
      const Real d = c_[r][i] - a_[r];
      d2 += d * d;
      cj += d * uj(r);
    }
    const Real y = g_.yaw_scale * dyaw + (c_[6][i] - a_[6]);
    const Real x = y / lap;
    const long k0 = static_cast<long>(x + (x >= 0.0 ? 0.5 : -0.5));
    out.ks[0] = k0;
    out.ks[1] = k0 + (y - static_cast<Real>(k0) * lap > 0.0 ? 1 : -1);
    const Real cos_mj = g_.unit[static_cast<std::size_t>(m_)].dot(uj);
    out.denom = g_.free_point[static_cast<std::size_t>(m_)] != 0
                    ? 1.0
                    : std::max<Real>(1.0 - cos_mj * cos_mj, kTiny);
    for (int n = 0; n < 2; ++n) {
      const Real yk = y - static_cast<Real>(out.ks[n]) * lap;
      out.q[n] = 0.25 * (d2 + yk * yk);
      out.f[n] = cj + yk * uj(6);
    }
    return out;
  }

  // The sample before j in the order the row visits them (m + 1, ..., and round to m - 1),
  // or -1 where j has none (the first, and a finite curve's sample 0).
  int predecessor(int j) const {
    const int M = g_.M;
    if (j == (m_ + 1) % M) return -1;
    if (j == 0) return g_.periodic ? M - 1 : -1;
    return j - 1;
  }
  // The sample after j in that order, or -1.
  int successor(int j) const {
    const int M = g_.M;
    const int next = j + 1 == M ? (g_.periodic ? 0 : -1) : j + 1;
    return next == m_ ? -1 : next;
  }

  // j's own bound (a distance, its slack taken off), with prev (at prev_j, or null: none)
  // the sample before it; after a dropped prev, a sign change leaves j its own |D| / 2 (the
  // critical point between them lies in one of their cells; the dropped one's is checked
  // against the query).
  Real own(int j, const Competitor& cj, const Competitor* prev, int prev_j,
           bool prev_dropped) const {
    const bool pair = prev != nullptr && !prev->free && !cj.free;
    Real out = kInf;
    for (int n = 0; n < 2; ++n) {
      Real bound = cj.free ? cj.q[n] : std::max(cj.q[n], cj.f[n] * cj.f[n] / cj.denom);
      Real slack_j = g_.cell_slack[static_cast<std::size_t>(j)];
      if (pair)
        for (int o = 0; o < 2; ++o)
          if (prev->ks[o] == cj.ks[n] && prev->f[o] * cj.f[n] <= 0.0) {
            if (prev_dropped) {
              bound = std::min(bound, cj.q[n]);
            } else {
              bound = std::min(cj.q[n], prev->q[o]);
              slack_j = std::max(slack_j, g_.cell_slack[static_cast<std::size_t>(prev_j)]);
            }
          }
      out = std::min(out, std::sqrt(bound) - slack_j);
    }
    return out;
  }

  // A kept prev before a dropped j: where the sign changes between them, prev competes from
  // its own |D| / 2 (inf: no change).
  Real before_drop(const Competitor& cj, const Competitor& prev, int prev_j) const {
    Real out = kInf;
    if (prev.free || cj.free) return out;
    for (int n = 0; n < 2; ++n)
      for (int o = 0; o < 2; ++o)
        if (prev.ks[o] == cj.ks[n] && prev.f[o] * cj.f[n] <= 0.0)
          out =
              std::min(out, std::sqrt(prev.q[o]) - g_.cell_slack[static_cast<std::size_t>(prev_j)]);
    return out;
  }

 private:
  const TubeGrid& g_;
  int m_;
  const Real* c_[8];
  Real a_[8];
};

// The local radius at grid sample m (before its own cell slack): the smallest, over the
// competitor samples j, of the distance a state can have from c(tau_m) with j's cell
// competing. dropped (or null): samples left out, their cells checked against the query
// instead (the competitor blocks). per_j (or null): each kept sample's own bound, for
// choosing what to drop.
Real radius_at(const TubeGrid& grid, int m, const std::vector<char>* dropped,
               std::vector<Real>* per_j) {
  const TubeRow row(grid, m);
  Real best = kInf;
  Competitor prev{};
  bool prev_dropped = false;
  for (int step = 1; step < grid.M; ++step) {
    const int j = (m + step) % grid.M;
    const Competitor cj = row.at(j);
    const int pj = row.predecessor(j);
    const bool j_dropped = dropped != nullptr && (*dropped)[static_cast<std::size_t>(j)] != 0;
    if (j_dropped) {
      if (pj >= 0 && !prev_dropped) best = std::min(best, row.before_drop(cj, prev, pj));
    } else {
      const Real own = row.own(j, cj, pj >= 0 ? &prev : nullptr, pj, prev_dropped);
      best = std::min(best, own);
      if (per_j != nullptr) (*per_j)[static_cast<std::size_t>(j)] = own;
    }
    prev = cj;
    prev_dropped = j_dropped;
  }
  return best;
}

}  // namespace

TubeRadii tube_radii(const TubeGrid& grid) {
  const int M = grid.M, N = grid.table_size, stride = grid.stride;
  const bool periodic = grid.periodic;
  const int intervals = periodic ? N : N - 1;
  const int blocks = (N + kPruneBlock - 1) / kPruneBlock;
  TubeRadii out;
  out.local.assign(static_cast<std::size_t>(M), kInf);
  out.competitor.assign(static_cast<std::size_t>(M), kInf);
  out.runs.assign(static_cast<std::size_t>(M), PackedRuns{});
  out.tiers.assign(static_cast<std::size_t>(M), RunTiers{});
  // A grid cell's table intervals: [first, first + count), cyclic for a periodic curve.
  const int reach = (stride + 1) / 2;
  auto cell = [&](int j, int& first, int& count) {
    const int i = j * stride;
    const bool last = !periodic && j == M - 1 && stride > 1;
    first = i - (last ? stride : reach);
    count = 2 * (last ? stride : reach);
    if (!periodic) {
      const int end = std::min(first + count, intervals);
      first = std::max(first, 0);
      count = std::max(end - first, 0);
    }
  };
  auto block_of = [&](int k) { return (periodic ? ((k % N) + N) % N : k) / kPruneBlock; };
  // Cells of more than a block's intervals are never inside a few blocks: nothing to drop.
  if (!competitor_runs_possible(N)) {
    for (int m = 0; m < M; ++m)
      out.local[static_cast<std::size_t>(m)] =
          radius_at(grid, m, nullptr, nullptr) - grid.cell_slack[static_cast<std::size_t>(m)];
    out.competitor = out.local;
    return out;
  }
  std::vector<Real> per_j(static_cast<std::size_t>(M));
  std::vector<char> dropped(static_cast<std::size_t>(M));
  std::vector<int> newly;  // the cells one greedy step drops
  std::vector<char> in_set(static_cast<std::size_t>(blocks));
  // Every table interval of grid cell j lies in a block of in_set (the greedy drops the cell).
  auto cell_in_set = [&](int j) {
    int f, n;
    cell(j, f, n);
    bool inside = n > 0;
    for (int k = f; k < f + n && inside; k += kPruneBlock)
      inside = in_set[static_cast<std::size_t>(block_of(k))] != 0;
    return inside && in_set[static_cast<std::size_t>(block_of(f + n - 1))] != 0;
  };
  for (int m = 0; m < M; ++m) {
    std::fill(per_j.begin(), per_j.end(), kInf);
    const Real local =
        radius_at(grid, m, nullptr, &per_j) - grid.cell_slack[static_cast<std::size_t>(m)];
    out.local[static_cast<std::size_t>(m)] = local;
    out.competitor[static_cast<std::size_t>(m)] = local;
    const TubeRow row(grid, m);
    std::fill(dropped.begin(), dropped.end(), 0);
    std::fill(in_set.begin(), in_set.end(), 0);
    CompetitorRuns runs;
    int chosen = 0, chosen_blocks[kCompetitorBlocks];
    // Greedy: drop the cell that limits the radius, with the blocks holding it, while the
    // set stays small (at most kCompetitorBlocks blocks in kCompetitorRuns runs).
    while (chosen < kCompetitorBlocks) {
      int worst = -1;
      for (int j = 0; j < M; ++j)
        if (!dropped[static_cast<std::size_t>(j)] &&
            (worst < 0 ||
             per_j[static_cast<std::size_t>(j)] < per_j[static_cast<std::size_t>(worst)]))
          worst = j;
      if (worst < 0 || !std::isfinite(per_j[static_cast<std::size_t>(worst)])) break;
      int first, count;
      cell(worst, first, count);
      if (count <= 0) break;
      // Its blocks, and a block between one of them and the set (one run, not two).
      int want[6], n_want = 0;
      auto wish = [&](int b) {
        if (b < 0 || b >= blocks || in_set[static_cast<std::size_t>(b)]) return;
        for (int t = 0; t < n_want; ++t)
          if (want[t] == b) return;
        want[n_want++] = b;
      };
      const int b0 = block_of(first), b1 = block_of(first + count - 1);
      wish(b0);
      wish(b1);
      for (int b : {b0, b1}) {
        if (b >= 2 && in_set[static_cast<std::size_t>(b - 2)]) wish(b - 1);
        if (b + 2 < blocks && in_set[static_cast<std::size_t>(b + 2)]) wish(b + 1);
      }
      bool ok = chosen + n_want <= kCompetitorBlocks;
      if (!ok) break;
      // The set's runs of consecutive blocks, at most kCompetitorRuns of them.
      int members[kCompetitorBlocks + 6], n_members = 0;
      for (int t = 0; t < chosen; ++t) members[n_members++] = chosen_blocks[t];
      for (int t = 0; t < n_want; ++t) members[n_members++] = want[t];
      for (int t = 1; t < n_members; ++t)  // insertion sort: at most 22 (no std::sort)
        for (int u = t; u > 0 && members[u - 1] > members[u]; --u)
          std::swap(members[u - 1], members[u]);
      CompetitorRuns next;
      int n_runs = 0;
      for (int t = 0; t < n_members && ok; ++t) {
        if (n_runs > 0 && members[t] == next.end[n_runs - 1]) {
          ++next.end[n_runs - 1];
        } else if (n_runs < kCompetitorRuns) {
          next.begin[n_runs] = members[t];
          next.end[n_runs] = members[t] + 1;
          ++n_runs;
        } else {
          ok = false;
        }
      }
      if (!ok) break;
      runs = next;
      for (int t = 0; t < n_want; ++t) {
        in_set[static_cast<std::size_t>(want[t])] = 1;
        chosen_blocks[chosen++] = want[t];
      }
      // Every cell now inside the set is dropped (at least the one that limited).
      newly.clear();
      for (int r = 0; r < kCompetitorRuns; ++r)
        for (int b = runs.begin[r]; b < runs.end[r]; ++b) {
          const int j_lo = std::max(0, (b * kPruneBlock) / stride - 1);
          const int j_hi = std::min(M - 1, ((b + 1) * kPruneBlock) / stride + 1);
          for (int j = j_lo; j <= j_hi; ++j) {
            if (dropped[static_cast<std::size_t>(j)]) continue;
            if (cell_in_set(j)) {
              dropped[static_cast<std::size_t>(j)] = 1;
              newly.push_back(j);
            }
          }
        }
      if (!dropped[static_cast<std::size_t>(worst)]) break;  // cannot happen: its blocks are in
      // The bounds again, where they changed: a dropped cell has none, and a kept cell's own
      // bound depends on the cell before it alone (radius_at's per_j, kept up to date).
      for (int j : newly) {
        per_j[static_cast<std::size_t>(j)] = kInf;
        const int next = row.successor(j);
        if (next >= 0 && row.predecessor(next) == j && !dropped[static_cast<std::size_t>(next)]) {
          const Competitor before = row.at(j);
          per_j[static_cast<std::size_t>(next)] = row.own(next, row.at(next), &before, j, true);
        }
      }
    }
    if (chosen == 0) continue;
    const Real r2 =
        radius_at(grid, m, &dropped, nullptr) - grid.cell_slack[static_cast<std::size_t>(m)];
    if (!(r2 > local)) continue;
    out.competitor[static_cast<std::size_t>(m)] = r2;
    // The runs in the order the greedy first took a block of each (its bound rose with them),
    // and the bound with only the first of them checked.
    int order[kCompetitorRuns], first_taken[kCompetitorRuns], n_runs = 0;
    for (int r = 0; r < kCompetitorRuns; ++r) {
      if (runs.begin[r] == runs.end[r]) continue;
      int t = 0;
      while (t < chosen && !(chosen_blocks[t] >= runs.begin[r] && chosen_blocks[t] < runs.end[r]))
        ++t;
      int pos = n_runs++;
      for (; pos > 0 && first_taken[pos - 1] > t; --pos) {
        order[pos] = order[pos - 1];
        first_taken[pos] = first_taken[pos - 1];
      }
      order[pos] = r;
      first_taken[pos] = t;
    }
    RunTiers& tiers = out.tiers[static_cast<std::size_t>(m)];
    for (int t = 0; t + 1 < n_runs; ++t) {
      std::fill(in_set.begin(), in_set.end(), 0);
      for (int u = 0; u <= t; ++u)
        for (int b = runs.begin[order[u]]; b < runs.end[order[u]]; ++b)
          in_set[static_cast<std::size_t>(b)] = 1;
      // The cells inside those blocks (as the greedy drops them).
      for (int j = 0; j < M; ++j) dropped[static_cast<std::size_t>(j)] = cell_in_set(j) ? 1 : 0;
      const Real rt =
          radius_at(grid, m, &dropped, nullptr) - grid.cell_slack[static_cast<std::size_t>(m)];
      if (!(rt > local)) continue;  // no better than the local tube: 0
      // As a fraction of the competitor bound (a cost: squared), rounded down.
      const Real f = std::min<Real>(std::max<Real>(rt, 0.0) / r2, 1.0);
      const Real scaled = std::floor(256.0 * f * f * (1.0 - by_scalar(1e-6, 1e-4f)));
      tiers[static_cast<std::size_t>(t)] =
          static_cast<std::uint8_t>(std::min<Real>(std::max<Real>(scaled, 0.0), 255.0));
    }
    PackedRuns& packed = out.runs[static_cast<std::size_t>(m)];
    for (int r = 0; r < n_runs; ++r) {
      packed[static_cast<std::size_t>(2 * r)] = static_cast<std::uint16_t>(runs.begin[order[r]]);
      packed[static_cast<std::size_t>(2 * r + 1)] = static_cast<std::uint16_t>(runs.end[order[r]]);
    }
  }
  return out;
}

void Tube::window(const Projector& s, const Solve& r, Real& a, Real& b) noexcept {
  const Point& p = r.p;
  a = b = p.tau;
  const bool periodic = s.trajectory_.periodic();
  const Real T = s.trajectory_.duration();
  // A critical point, or an end with the cost falling into it.
  const bool interior = r.status == ProjectionStatus::converged;
  const bool minimum = interior || (r.status == ProjectionStatus::clamped_start && p.g >= 0.0) ||
                       (r.status == ProjectionStatus::clamped_end && p.g <= 0.0);
  // At an end, the slope into the domain: the cost rises by at least 2 slope u there.
  const Real slope = interior ? 0.0 : std::abs(p.g);
  if (!minimum || !(p.H > 0.0 || slope > 0.0) || !(p.cost >= 0.0)) return;
  Real tau = p.tau;
  if (periodic) tau -= T * std::floor(tau * s.inverse_duration_);
  if (!(tau >= 0.0 && tau <= T)) return;
  const int N = s.table_size_;
  const int intervals = periodic ? N : N - 1;
  const int blocks = static_cast<int>(s.bound_block_radius_.size());
  const int k = std::min(std::max(static_cast<int>(tau / s.spacing_), 0), intervals - 1);
  const int own = k / kPruneBlock;
  // Bounds over the answer's block and its two neighbours, which the window stays inside.
  const int b0 = std::max(own - 1, 0), b1 = std::min(own + 1, blocks - 1);
  Real L = 0.0, A = 0.0, J = 0.0, jumps = 0.0;
  for (int i = b0; i <= b1; ++i) {
    L = std::max(L, s.bound_block_speed_[static_cast<std::size_t>(i)]);
    A = std::max(A, s.bound_block_accel_[static_cast<std::size_t>(i)]);
    J = std::max(J, s.bound_block_jerk_[static_cast<std::size_t>(i)]);
    jumps += s.bound_block_accel_jump_[static_cast<std::size_t>(i)];
  }
  const Real lo = Table::sample_tau(s, b0 * kPruneBlock);
  const Real hi = std::min(Table::sample_tau(s, std::min((b1 + 1) * kPruneBlock, intervals)), T);
  // A jump of z_d'' at a piece boundary moves H by at most |e| times the jump, |e| <= sqrt(cost)
  // + L (hi - lo) inside: the curvature left for the bound below (as in taylor_bound).
  const Real H = p.H - (std::sqrt(p.cost) + L * (hi - lo)) * jumps;
  if (!(H > 0.0 || slope > 0.0)) return;
  // g' = H = |z_d'|^2 - e.z_d'' (P inner products) moves at |dH/dt| = |3 z_d'.z_d'' -
  // e.z_d^(3)| <= D(u) = 3 L A + (sqrt(cost) + L u) J at u = |t - tau| (|e| grows at most
  // by L u). From g(tau) = 0 (or of the sign that falls into an end), the cost at t is at
  // least cost + u phi(u), phi(u) = 2 slope + H u - D(u) u^2 / 3: no lower while phi >= 0.
  const Real B = 3.0 * L * A + std::sqrt(p.cost) * J;
  Real w = 0.0;
  if (H > 0.0) {  // phi(u) >= 2 slope where D(u) u <= 3 H
    const Real disc = B * B + 12.0 * L * J * H;
    w = B > 0.0 ? 6.0 * H / (B + std::sqrt(disc)) : kInf;
  }
  if (slope > 0.0 && std::isfinite(w)) {
    // phi is concave with phi(0) = 2 slope > 0: phi >= 0 on [0, u] once phi(u) >= 0, and
    // the chord's zero between a point where phi >= 0 and one where phi < 0 is such a u.
    const auto phi = [&](Real u) { return 2.0 * slope + H * u - (B + L * J * u) * u * u / 3.0; };
    // Past phi's root: the root of phi without its cubic term (which is <= 0).
    Real out = B > 0.0 ? 1.5 * (H + std::sqrt(H * H + 8.0 * slope * B / 3.0)) / B
                       : (H < 0.0 ? -2.0 * slope / H : kInf);
    if (std::isfinite(out) && out > w) {
      Real in = w, f_in = phi(w), f_out = phi(out);
      for (int step = 0; step < 3 && f_out < 0.0; ++step) {
        const Real u = in + (out - in) * f_in / (f_in - f_out);
        const Real f = phi(u);
        if (!(u > in && u < out)) break;
        if (f >= 0.0) {
          in = u;
          f_in = f;
        } else {
          out = u;
          f_out = f;
        }
      }
      w = f_out >= 0.0 ? out : in;
    }
  }
  w *= 1.0 - by_scalar(1e-6, 1e-4f);
  // A slope-only window narrower than a tenth of a table spacing would cost the search an
  // evaluation at its edge for nothing (an end at rest, where the slope is rounding).
  if (!(H > 0.0) && !(w >= 0.1 * s.spacing_)) return;
  // No yaw wrap inside: the wrapped yaw error stays below pi.
  if (s.max_yaw_rate_ > 0.0) w = std::min<Real>(w, 0.99 * (kPi - std::abs(p.ey)) / s.max_yaw_rate_);
  // No knot inside (the cost may jump there).
  if (!s.knots_.empty()) {
    auto it = std::lower_bound(s.knots_.begin(), s.knots_.end(), tau);
    if (it != s.knots_.end()) w = std::min(w, *it - tau);
    if (it != s.knots_.begin()) w = std::min(w, tau - *(it - 1));
  }
  if (!(w > 0.0)) return;
  a = std::max(tau - w, lo);
  b = std::min(tau + w, hi);
}

bool Tube::certify(const Projector& s, const Vec7& z, const Solve& r, int cap, int& evaluations,
                   Real slack) noexcept {
  const Point& p = r.p;
  if (s.far_cost_.empty()) return true;
  const std::size_t k = cell(s, p.tau);
  if (p.cost <= s.far_cost_[k]) return true;
  // The competitor blocks' bounds use the triangle inequality: P without yaw coupling only.
  const auto& runs = s.competitor_blocks_[k];
  const Real bound = s.competitor_cost_[k];
  if (s.yaw_coupled_ || !(p.cost <= bound)) return false;
  if (runs[0] == runs[1]) return false;  // none (the first run is filled first)
  // The fewest runs whose tier holds the answer's cost.
  int count = kCompetitorRuns;
  const RunTiers& tiers = s.competitor_tiers_[k];
  for (int t = 0; t + 1 < kCompetitorRuns; ++t)
    if (p.cost <= bound * (static_cast<Real>(tiers[static_cast<std::size_t>(t)]) * (1.0 / 256.0))) {
      count = t + 1;
      break;
    }
  return BranchAndBound::certify_blocks(s, z, Table::prepare(s, z), r, evaluations, runs, count,
                                        cap, slack);
}

}  // namespace projection

using projection::kInf;
using projection::kMaxFarSamples;

projection::TubeGrid Projector::tube_grid(projection::SampleJets&& jets) {
  const bool periodic = trajectory_.periodic();
  const Real T = trajectory_.duration();
  const int N = table_size_;
  // The jets' storage becomes the grid's (each grid sample m reads sample m * stride >= m).
  std::vector<Vec7> tangent = std::move(jets.tangent);
  std::vector<Real> yaw = std::move(jets.yaw);
  const int stride = (N + kMaxFarSamples - 1) / kMaxFarSamples;
  const int M = periodic ? N / stride : (N - 1) / stride + 1;
  // Cumulative turning of the whitened tangent (stationary samples carry no direction), kept
  // at the grid samples.
  std::vector<Real> cum(static_cast<std::size_t>(M));
  Real turned = 0.0;
  const Real still = std::max(options_.degenerate_speed, by_scalar(1e-12, 1e-5f) * max_speed_);
  auto angle = [](const Vec7& a, const Vec7& b) {
    const Real c = a.dot(b);
    const Real s2 = std::max<Real>(a.squaredNorm() * b.squaredNorm() - c * c, 0.0);
    return std::atan2(std::sqrt(s2), c);
  };
  int last = -1;
  for (int i = 0; i < N; ++i) {
    const Vec7& t = tangent[static_cast<std::size_t>(i)];
    Real add = 0.0;
    if (t.norm() > still) {
      if (last >= 0) add = angle(tangent[static_cast<std::size_t>(last)], t);
      last = i;
    }
    turned += add;
    if (i % stride == 0 && i / stride < M) cum[static_cast<std::size_t>(i / stride)] = turned;
  }
  Real total_turning = turned;
  if (periodic && last >= 0) {
    int first_moving = 0;
    while (tangent[static_cast<std::size_t>(first_moving)].norm() <= still) ++first_moving;
    total_turning += angle(tangent[static_cast<std::size_t>(last)],
                           tangent[static_cast<std::size_t>(first_moving)]);
  }
  // On a grid of at most kMaxFarSamples (O(M^2), construction only):
  //  - the local tube: for each grid sample m, a radius r_m such that a state within r_m of
  //    c(tau_m) has no second minimizer. A competitor sigma of the answer tau costs at most
  //    r^2, so |D| <= 2 r for the chord D = c(sigma) - c(tau) (taken the way round the yaw
  //    circle that the state's yaw error takes). If sigma is a critical point like tau, the
  //    state also lies on both normal hyperplanes, so r >= |D.u_sigma| / sin(u_tau, u_sigma)
  //    (u the unit tangents; this is the radius for a circle, and tends to the radius of
  //    curvature for close samples). Ends of a finite maneuver (KKT points) and points at
  //    rest compete from |D| / 2 alone. The yaw error wraps: the cost is not smooth across
  //    the yaw cut, so the two nearest turns of the yaw circle both count.
  //  - the reported bottleneck: the smallest distance to parts of the curve reached only with
  //    the tangent turning by more than pi/2, the yaw by more than pi, or another turn of the
  //    yaw circle than along the curve.
  far_spacing_ = stride * spacing_;
  inverse_far_spacing_ = 1.0 / far_spacing_;
  inverse_duration_ = 1.0 / T;
  const Real period_yaw =
      yaw.back() + wrap_angle(yaw.front() - yaw.back()) - yaw.front();  // periodic only
  std::vector<char> free_point(static_cast<std::size_t>(M));  // competes without being critical
  for (int m = 0; m < M; ++m) {
    const std::size_t i = static_cast<std::size_t>(m) * stride;
    yaw[static_cast<std::size_t>(m)] = yaw[i];
    const Real speed = tangent[i].norm();
    tangent[static_cast<std::size_t>(m)] =
        speed > still ? Vec7(tangent[i] / speed) : Vec7::Zero();  // zero where at rest
    free_point[static_cast<std::size_t>(m)] =
        (!periodic && (m == 0 || m == M - 1)) || !(speed > still);
  }
  yaw.resize(static_cast<std::size_t>(M));
  tangent.resize(static_cast<std::size_t>(M));
  // Curve points lie within half a grid step of a grid sample (up to a whole step beyond
  // the last one of a finite maneuver when the grid is coarser than the table), so within
  // cell_slack = (the speed bound there) x that step: local speeds, so that the tube is not
  // shrunk to nothing near where the maneuver is at rest.
  std::vector<Real> cell_slack(static_cast<std::size_t>(M));
  {
    const int reach = (stride + 1) / 2;
    const int intervals = periodic ? N : N - 1;
    for (int m = 0; m < M; ++m) {
      const int i = m * stride;
      const bool last = !periodic && m == M - 1 && stride > 1;
      Real v = 0.0;
      for (int k = i - (last ? stride : reach); k < i + (last ? stride : reach); ++k) {
        const int kk = periodic ? ((k % N) + N) % N : std::min(std::max(k, 0), intervals - 1);
        v = std::max(v, interval_speed_[static_cast<std::size_t>(kk)]);
      }
      cell_slack[static_cast<std::size_t>(m)] = v * far_spacing_ * (last ? 1.0 : 0.5);
    }
  }
  projection::TubeGrid grid;
  grid.M = M;
  grid.table_size = N;
  grid.stride = stride;
  grid.periodic = periodic;
  grid.yaw_scale = yaw_scale_;
  grid.table = table_.data();
  grid.row_stride = static_cast<std::size_t>(table_stride_);
  grid.cum = std::move(cum);
  grid.cum_yaw = std::move(yaw);
  grid.unit = std::move(tangent);
  grid.free_point = std::move(free_point);
  grid.cell_slack = std::move(cell_slack);
  grid.period_yaw = period_yaw;
  grid.total_turning = total_turning;
  return grid;
}

void Projector::build_tube(projection::SampleJets&& jets) {
  const Real rho = jets.rho;
  const projection::TubeGrid grid = tube_grid(std::move(jets));
  const Real bottleneck2 = projection::far_bottleneck2(grid);
  projection::TubeRadii radii = projection::tube_radii(grid);
  const bool periodic = trajectory_.periodic();
  const int stride = grid.stride;
  // Curve points lie within max_speed * grid / 2 of a grid sample (up to a whole grid step
  // before the end of a finite maneuver when the grid is coarser than the table).
  const Real slack = (!periodic && stride > 1 ? 1.5 : 1.0) * far_spacing_ * max_speed_;
  const Real b = std::sqrt(bottleneck2);
  const Real min_bottleneck = std::isfinite(b) ? std::max<Real>(b - slack, 0.0) : kInf;
  // The radii's storage becomes the costs' (no copy beside them).
  auto squared = [](std::vector<Real>& radius) {
    for (Real& r : radius) {
      const Real c = std::max<Real>(r, 0.0);
      r = std::isfinite(c) ? c * c : kInf;
    }
  };
  squared(radii.local);
  squared(radii.competitor);
  far_cost_ = std::move(radii.local);
  competitor_cost_ = std::move(radii.competitor);
  competitor_blocks_ = std::move(radii.runs);
  competitor_tiers_ = std::move(radii.tiers);
  tube_.rho_local = rho;
  tube_.bottleneck = min_bottleneck;
  const Real radius = std::min<Real>(rho, 0.5 * min_bottleneck);
  tube_.c_star = radius * radius;
}

void Projector::bound_capsules() {
  using projection::kPruneBlock;
  using projection::Table;
  const int N = table_size_;
  if (!projection::competitor_runs_possible(N)) return;
  const bool periodic = trajectory_.periodic();
  const Real T = trajectory_.duration();
  const int intervals = periodic ? N : N - 1;
  const int blocks = (N + kPruneBlock - 1) / kPruneBlock;
  capsule_radius_.assign(static_cast<std::size_t>(projection::capsule_count(blocks)), kInf);
  int offset = 0;
  for (int l = 0; l < projection::kCapsuleLevels; ++l) {
    capsule_offset_[l] = offset;
    offset += blocks >> l;
  }
  if (yaw_coupled_) return;  // the certificate needs the triangle inequality: never asked
  const Real half = kPi * yaw_scale_, period = 2.0 * half;
  const Real* row[8];
  for (int r = 0; r < 8; ++r) row[r] = table_.data() + static_cast<std::size_t>(r) * table_stride_;
  auto sample = [&](int i) { return i >= N ? i - N : i; };  // periodic: sample N is sample 0
  // Where the pieces of a piecewise polynomial meet (summed like the trajectory's own breaks):
  // z_d' or the state itself may jump there, so the chord bound below stops at them.
  const auto& durations = trajectory_.piece_durations();
  const bool pieces = trajectory_.kind() == Trajectory::Kind::piecewise_polynomial;
  // A state at tau in table coordinates, its yaw unwrapped from y0, the unwrapped scaled yaw
  // of the sample at tau0 (whose table yaw is wrapped0): the interval moves it by less than
  // half a turn.
  StateJet jet;
  auto point = [&](Real tau, Real y0, Real wrapped0) {
    trajectory_.evaluate_state(tau, jet);
    const Eigen::Matrix<Real, 6, 1> pv = jet.z.head<6>();
    Vec7 out;
    out.head<6>() = scan_U_ * pv;
    out(6) =
        y0 + Table::wrap_scaled(yaw_scale_ * wrap_angle(jet.z(zi::psi)) - wrapped0, half, period);
    return out;
  };
  for (int l = 0; l < projection::kCapsuleLevels; ++l) {
    std::size_t piece = 0;  // the next piece boundary: after `piece` pieces, at `boundary`
    Real boundary = durations.empty() ? kInf : durations[0];
    for (int n = 0; n < (blocks >> l); ++n) {
      const int k0 = (n << l) * kPruneBlock;
      const int k1 = std::min(((n + 1) << l) * kPruneBlock, intervals);
      if (k0 >= k1) {  // no interval: nothing to hold
        capsule_radius_[static_cast<std::size_t>(capsule_offset_[l] + n)] = 0.0;
        continue;
      }
      // The chord as the query sees it (BranchAndBound's capsule test).
      const int i0 = k0, i1 = sample(k1);
      Vec7 a, d;
      for (int r = 0; r < 6; ++r) {
        a(r) = row[r][i0];
        d(r) = row[r][i1] - row[r][i0];
      }
      a(6) = row[7][i0];
      d(6) = Table::wrap_scaled(row[7][i1] - row[7][i0], half, period);
      const Real dd = d.squaredNorm();
      auto distance = [&](const Vec7& x) {
        const Vec7 e = x - a;
        const Real t = dd > 0.0 ? std::min<Real>(std::max<Real>(e.dot(d) / dd, 0.0), 1.0) : 0.0;
        return (e - t * d).norm();
      };
      Real r = 0.0, size = a.norm() + d.norm();
      Real y = a(6);  // the unwrapped scaled yaw of sample k
      bool unwrapped = true;
      for (int k = k0; k < k1 && unwrapped; ++k) {
        const int i = sample(k), j = sample(k + 1);
        // Within an interval the yaw moves by less than half a turn: the sampled difference,
        // wrapped, is its move.
        if (!(interval_yaw_rate_[static_cast<std::size_t>(k)] * spacing_ < 0.5 * half)) {
          unwrapped = false;
          break;
        }
        const Real t0 = Table::sample_tau(*this, k);
        const Real t1 = k + 1 >= N ? T : Table::sample_tau(*this, k + 1);
        Vec7 x;
        for (int rr = 0; rr < 6; ++rr) x(rr) = row[rr][i];
        x(6) = y;
        Real far = distance(x);
        const Real y1 = y + Table::wrap_scaled(row[7][j] - row[7][i], half, period);
        for (int rr = 0; rr < 6; ++rr) x(rr) = row[rr][j];
        x(6) = y1;
        far = std::max(far, distance(x));
        size = std::max(size, x.norm());
        // The piece boundaries in (t0, t1], and for a periodic curve its end T (the sample
        // there is the value at 0): both one-sided limits, and the widest smooth stretch.
        Real widest = 0.0, last = t0;
        auto limits = [&](Real tb) {
          const Vec7 left = point(std::nextafter(tb, -kInf), y, row[7][i]);
          far = std::max(far, distance(left));
          size = std::max(size, left.norm());
          if (tb < t1) {
            const Vec7 right = point(tb, y, row[7][i]);
            far = std::max(far, distance(right));
          }
          widest = std::max(widest, tb - last);
          last = tb;
        };
        if (pieces) {
          while (piece + 1 < durations.size() && boundary <= t0) boundary += durations[++piece];
          while (piece + 1 < durations.size() && boundary <= t1) {
            limits(boundary);
            boundary += durations[++piece];
          }
        }
        if (periodic && k + 1 == N) limits(T);
        widest = std::max(widest, t1 - last);
        // On a smooth stretch of width w the curve is within A w^2 / 8 of its chord, and the
        // chord within the farther of its ends' distances (the distance to a segment is
        // convex along a line).
        const Real A = interval_accel_[static_cast<std::size_t>(k)];
        r = std::max<Real>(r, far + 0.125 * A * widest * widest);
        y = y1;
      }
      if (!unwrapped) continue;  // inf: never excludes
      // Rounding: relative in the sums, absolute a few ulps of the points' size.
      capsule_radius_[static_cast<std::size_t>(capsule_offset_[l] + n)] =
          r * (1.0 + by_scalar(1e-12, 1e-4f)) + 64.0 * kEps * (1.0 + size) + kTiny;
    }
  }
}

}  // namespace MANREG_ABI
}  // namespace manreg
