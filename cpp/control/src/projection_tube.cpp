// The uniqueness tube's build (the certificate itself: projection_tube.hpp).
#include "projection_tube.hpp"

#include <algorithm>
#include <cmath>

#include "projection_table.hpp"

namespace manreg {
namespace projection {

std::vector<double> far_bottleneck2(const TubeGrid& grid) {
  const int M = grid.M;
  const bool periodic = grid.periodic;
  const double yaw_scale = grid.yaw_scale;
  const double total_turning = grid.total_turning, period_yaw = grid.period_yaw;
  const std::vector<double>& coarse = grid.coarse;
  const std::vector<double>& cum = grid.cum;
  const std::vector<double>& cum_yaw = grid.cum_yaw;
  std::vector<double> bottleneck2(static_cast<std::size_t>(M), kInf);
  const double quarter = 0.5 * kPi;
  const double lap = 2.0 * kPi * yaw_scale;
  const long period_turns = periodic ? std::lround(period_yaw / (2.0 * kPi)) : 0;
  for (int m = 0; m < M; ++m) {
    const double base = cum[static_cast<std::size_t>(m)];
    const double base_yaw = cum_yaw[static_cast<std::size_t>(m)];
    const double* c[8];
    double a[8];
    for (int r = 0; r < 8; ++r) {
      c[r] = coarse.data() + static_cast<std::size_t>(r) * M;
      a[r] = c[r][m];
    }
    double best_far = bottleneck2[static_cast<std::size_t>(m)];
    for (int j = m + 1; j < M; ++j) {
      double d2 = 0.0;
      for (int r = 0; r < 6; ++r) {
        const double d = c[r][j] - a[r];
        d2 += d * d;
      }
      // Whitened yaw difference along the forward path; its nearest turn k0 of the yaw circle.
      const double dyaw = cum_yaw[static_cast<std::size_t>(j)] - base_yaw;
      const double y = yaw_scale * dyaw + (c[6][j] - a[6]);
      const double x = y / lap;
      const long k0 = static_cast<long>(x + (x >= 0.0 ? 0.5 : -0.5));
      const double rest = y - static_cast<double>(k0) * lap;  // |rest| <= lap / 2
      const long k1 = k0 + (rest > 0.0 ? 1 : -1);             // the next nearest turn

      const double turn = cum[static_cast<std::size_t>(j)] - base;
      const bool near_forward = turn <= quarter && std::abs(dyaw) <= kPi;
      const bool near_backward =
          periodic && total_turning - turn <= quarter && std::abs(dyaw - period_yaw) <= kPi;
      auto taken = [&](long k) {
        return (near_forward && k == 0) || (near_backward && k == period_turns);
      };
      if (!taken(k0) || !taken(k1)) {
        const double dy = !taken(k0) ? std::abs(rest) : lap - std::abs(rest);
        const double far2 = d2 + dy * dy;
        best_far = std::min(best_far, far2);
        bottleneck2[static_cast<std::size_t>(j)] =
            std::min(bottleneck2[static_cast<std::size_t>(j)], far2);
      }
    }
    bottleneck2[static_cast<std::size_t>(m)] = best_far;
  }
  return bottleneck2;
}

std::vector<double> local_radii(const TubeGrid& grid) {
  const int M = grid.M;
  const bool periodic = grid.periodic;
  const double yaw_scale = grid.yaw_scale;
  const double period_yaw = grid.period_yaw;
  const std::vector<double>& coarse = grid.coarse;
  const std::vector<double>& cum_yaw = grid.cum_yaw;
  const std::vector<Vec7>& unit = grid.unit;
  const std::vector<char>& free_point = grid.free_point;
  const std::vector<double>& cell_slack = grid.cell_slack;
  const double lap = 2.0 * kPi * yaw_scale;
  std::vector<double> local(static_cast<std::size_t>(M), kInf);
  // Local tube: every other sample j (in order along the curve, so that the sign of
  // f = D.u_j can be followed: where it changes between two samples the hyperplanes meet
  // arbitrarily close to c_m, and only |D| / 2 is left), for the two nearest turns of the
  // yaw circle.
  for (int m = 0; m < M; ++m) {
    const double base_yaw = cum_yaw[static_cast<std::size_t>(m)];
    const Vec7& um = unit[static_cast<std::size_t>(m)];
    const bool m_free = free_point[static_cast<std::size_t>(m)] != 0;
    const double* c[8];
    double a[8];
    for (int r = 0; r < 8; ++r) {
      c[r] = coarse.data() + static_cast<std::size_t>(r) * M;
      a[r] = c[r][m];
    }
    double best = kInf;  // a distance: min over competitors j of sqrt(bound) - slack
    long prev_k[2] = {0, 0};
    double prev_f[2] = {0.0, 0.0}, prev_q[2] = {0.0, 0.0};
    bool have_prev = false;
    int prev_j = m;
    for (int step = 1; step < M; ++step) {
      int j = m + step;
      double dyaw;
      if (periodic) {
        const bool wrapped = j >= M;
        if (wrapped) j -= M;
        dyaw = cum_yaw[static_cast<std::size_t>(j)] - base_yaw + (wrapped ? period_yaw : 0.0);
      } else {
        if (j >= M) j -= M;  // then 0 .. m - 1: not contiguous with the part after m
        if (j == 0) have_prev = false;
        dyaw = cum_yaw[static_cast<std::size_t>(j)] - base_yaw;
      }
      const Vec7& uj = unit[static_cast<std::size_t>(j)];
      const bool j_free = free_point[static_cast<std::size_t>(j)] != 0;
      double d2 = 0.0, cj = 0.0;
      for (int r = 0; r < 6; ++r) {
        const double d = c[r][j] - a[r];
        d2 += d * d;
        cj += d * uj(r);
      }
      const double y = yaw_scale * dyaw + (c[6][j] - a[6]);
      const double x = y / lap;
      const long k0 = static_cast<long>(x + (x >= 0.0 ? 0.5 : -0.5));
      const long ks[2] = {k0, k0 + (y - static_cast<double>(k0) * lap > 0.0 ? 1 : -1)};
      const double cos_mj = um.dot(uj);
      const double denom = m_free ? 1.0 : std::max(1.0 - cos_mj * cos_mj, 1e-300);
      double f[2], q[2];
      for (int n = 0; n < 2; ++n) {
        const double yk = y - static_cast<double>(ks[n]) * lap;
        q[n] = 0.25 * (d2 + yk * yk);
        f[n] = cj + yk * uj(6);
        double bound = j_free ? q[n] : std::max(q[n], f[n] * f[n] / denom);
        double slack_j = cell_slack[static_cast<std::size_t>(j)];
        if (have_prev && !j_free)
          for (int o = 0; o < 2; ++o)
            if (prev_k[o] == ks[n] && prev_f[o] * f[n] <= 0.0) {
              bound = std::min(q[n], prev_q[o]);
              slack_j = std::max(slack_j, cell_slack[static_cast<std::size_t>(prev_j)]);
            }
        best = std::min(best, std::sqrt(bound) - slack_j);
      }
      for (int n = 0; n < 2; ++n) {
        prev_k[n] = ks[n];
        prev_f[n] = j_free ? 0.0 : f[n];  // a free point restarts the sign
        prev_q[n] = q[n];
      }
      have_prev = !j_free;
      prev_j = j;
    }
    local[static_cast<std::size_t>(m)] = best - cell_slack[static_cast<std::size_t>(m)];
  }
  return local;
}

}  // namespace projection

using projection::kInf;
using projection::kMaxFarSamples;

projection::TubeGrid Projector::tube_grid(const projection::SampleJets& jets) {
  const bool periodic = trajectory_.periodic();
  const double T = trajectory_.duration();
  const int N = table_size_;
  const std::vector<Vec7>& tangent = jets.tangent;
  const std::vector<double>& yaw = jets.yaw;
  // Cumulative turning of the whitened tangent (stationary samples carry no direction).
  std::vector<double> turning(static_cast<std::size_t>(N), 0.0);
  const double still = std::max(options_.degenerate_speed, 1e-12 * max_speed_);
  auto angle = [](const Vec7& a, const Vec7& b) {
    const double c = a.dot(b);
    const double s2 = std::max(a.squaredNorm() * b.squaredNorm() - c * c, 0.0);
    return std::atan2(std::sqrt(s2), c);
  };
  int last = -1;
  for (int i = 0; i < N; ++i) {
    const Vec7& t = tangent[static_cast<std::size_t>(i)];
    double add = 0.0;
    if (t.norm() > still) {
      if (last >= 0) add = angle(tangent[static_cast<std::size_t>(last)], t);
      last = i;
    }
    turning[static_cast<std::size_t>(i)] =
        (i > 0 ? turning[static_cast<std::size_t>(i - 1)] : 0.0) + add;
  }
  double total_turning = turning.back();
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
  const int stride = (N + kMaxFarSamples - 1) / kMaxFarSamples;
  const int M = periodic ? N / stride : (N - 1) / stride + 1;
  far_spacing_ = stride * spacing_;
  inverse_far_spacing_ = 1.0 / far_spacing_;
  inverse_duration_ = 1.0 / T;
  std::vector<double> coarse(static_cast<std::size_t>(8) * M);
  std::vector<double> cum(static_cast<std::size_t>(M)), cum_yaw(static_cast<std::size_t>(M));
  std::vector<Vec7> unit(static_cast<std::size_t>(M));        // zero where at rest
  std::vector<char> free_point(static_cast<std::size_t>(M));  // competes without being critical
  for (int m = 0; m < M; ++m) {
    const std::size_t i = static_cast<std::size_t>(m) * stride;
    for (int r = 0; r < 8; ++r)
      coarse[static_cast<std::size_t>(r) * M + m] =
          table_[static_cast<std::size_t>(r) * table_stride_ + i];
    cum[static_cast<std::size_t>(m)] = turning[i];
    cum_yaw[static_cast<std::size_t>(m)] = yaw[i];
    const double speed = tangent[i].norm();
    unit[static_cast<std::size_t>(m)] = speed > still ? Vec7(tangent[i] / speed) : Vec7::Zero();
    free_point[static_cast<std::size_t>(m)] =
        (!periodic && (m == 0 || m == M - 1)) || !(speed > still);
  }
  const double period_yaw =
      yaw.back() + wrap_angle(yaw.front() - yaw.back()) - yaw.front();  // periodic only
  // Curve points lie within half a grid step of a grid sample (up to a whole step beyond
  // the last one of a finite maneuver when the grid is coarser than the table), so within
  // cell_slack = (the speed bound there) x that step: local speeds, so that the tube is not
  // shrunk to nothing near where the maneuver is at rest.
  std::vector<double> cell_slack(static_cast<std::size_t>(M));
  {
    const int reach = (stride + 1) / 2;
    const int intervals = periodic ? N : N - 1;
    for (int m = 0; m < M; ++m) {
      const int i = m * stride;
      const bool last = !periodic && m == M - 1 && stride > 1;
      double v = 0.0;
      for (int k = i - (last ? stride : reach); k < i + (last ? stride : reach); ++k) {
        const int kk = periodic ? ((k % N) + N) % N : std::min(std::max(k, 0), intervals - 1);
        v = std::max(v, interval_speed_[static_cast<std::size_t>(kk)]);
      }
      cell_slack[static_cast<std::size_t>(m)] = v * far_spacing_ * (last ? 1.0 : 0.5);
    }
  }
  projection::TubeGrid grid;
  grid.M = M;
  grid.stride = stride;
  grid.periodic = periodic;
  grid.yaw_scale = yaw_scale_;
  grid.coarse = std::move(coarse);
  grid.cum = std::move(cum);
  grid.cum_yaw = std::move(cum_yaw);
  grid.unit = std::move(unit);
  grid.free_point = std::move(free_point);
  grid.cell_slack = std::move(cell_slack);
  grid.period_yaw = period_yaw;
  grid.total_turning = total_turning;
  return grid;
}

void Projector::build_tube(const projection::SampleJets& jets) {
  const projection::TubeGrid grid = tube_grid(jets);
  const std::vector<double> bottleneck2 = projection::far_bottleneck2(grid);
  const std::vector<double> local = projection::local_radii(grid);
  const bool periodic = trajectory_.periodic();
  const int M = grid.M, stride = grid.stride;
  const double rho = jets.rho;
  // Curve points lie within max_speed * grid / 2 of a grid sample (up to a whole grid step
  // before the end of a finite maneuver when the grid is coarser than the table).
  const double slack = (!periodic && stride > 1 ? 1.5 : 1.0) * far_spacing_ * max_speed_;
  far_cost_.assign(static_cast<std::size_t>(M), kInf);
  double min_bottleneck = kInf;
  for (int m = 0; m < M; ++m) {
    const double b = std::sqrt(bottleneck2[static_cast<std::size_t>(m)]);
    if (std::isfinite(b)) min_bottleneck = std::min(min_bottleneck, std::max(b - slack, 0.0));
    const double r = std::max(local[static_cast<std::size_t>(m)], 0.0);
    far_cost_[static_cast<std::size_t>(m)] = std::isfinite(r) ? r * r : kInf;
  }
  tube_.rho_local = rho;
  tube_.bottleneck = min_bottleneck;
  const double radius = std::min(rho, 0.5 * min_bottleneck);
  tube_.c_star = radius * radius;
}

}  // namespace manreg
