// Trajectory families that are hard for a projection: laps that nearly overlap, crossings,
// yaw ramps through +-pi, pieces that jump at their knots, take-offs into a hover plateau,
// random Crazyflie-like polynomials, and the bundled Crazyswarm files.
#pragma once

#include <cmath>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include "manreg/gains.hpp"
#include "manreg/trajectory.hpp"
#include "test_support.hpp"

namespace manreg_test {

constexpr int kC = manreg::Trajectory::kCoefficients;

inline double& coef(std::vector<double>& c, int piece, int channel, int power) {
  return c[static_cast<std::size_t>((piece * manreg::Trajectory::kChannels + channel) * kC +
                                    power)];
}

// n laps of a circle of radius r at `speed`, rising `rise` m per lap (NED: z decreasing),
// starting at (r, 0) heading +y; a quintic spline through 100 samples per lap.
inline manreg::Trajectory helix(int laps, double r, double speed, double rise, double yaw = 0.0) {
  const double w = speed / r, period = 2.0 * manreg::kPi / w;
  const int n = 100 * laps + 1;
  std::vector<double> t(n), psi(n, yaw);
  std::vector<manreg::Vec3> p(n);
  for (int i = 0; i < n; ++i) {
    t[i] = laps * period * i / (n - 1);
    p[i] =
        manreg::Vec3(r * std::cos(w * t[i]), r * std::sin(w * t[i]), -1.0 - rise * t[i] / period);
  }
  return manreg::Trajectory::from_samples(t, p, psi);
}

// x = speed tau, 1 m up, yaw = yaw0 + rate tau: one straight piece.
inline manreg::Trajectory yaw_ramp(double duration, double speed, double yaw0, double rate) {
  std::vector<double> c(static_cast<std::size_t>(manreg::Trajectory::kChannels * kC), 0.0);
  coef(c, 0, 0, 1) = speed;
  coef(c, 0, 2, 0) = -1.0;
  coef(c, 0, 3, 0) = yaw0;
  coef(c, 0, 3, 1) = rate;
  return manreg::Trajectory::piecewise_polynomial({duration}, c, false);
}

// Cubic pieces through random waypoints with matching velocities (C^1), each piece's start
// then moved by up to `jump` (m) on every axis: the rounding of real data at its knots.
inline manreg::Trajectory jumpy_polynomial(int pieces, double jump, double piece_time = 0.5) {
  std::vector<double> d(pieces, piece_time);
  std::vector<double> c(static_cast<std::size_t>(pieces * manreg::Trajectory::kChannels * kC), 0.0);
  manreg::Vec3 p = uniform3(-1, 1), v = uniform3(-0.5, 0.5);
  double yaw = uniform(-3, 3), yaw_rate = uniform(-0.5, 0.5);
  for (int k = 0; k < pieces; ++k) {
    const manreg::Vec3 p1 = p + piece_time * v + uniform3(-0.2, 0.2);
    const manreg::Vec3 v1 = uniform3(-0.8, 0.8);
    const double h = piece_time;
    for (int a = 0; a < 4; ++a) {
      const double x0 = a < 3 ? p(a) + (k > 0 ? uniform(-jump, jump) : 0.0) : yaw;
      const double x1 = a < 3 ? p1(a) : yaw + h * yaw_rate;
      const double v0 = a < 3 ? v(a) : yaw_rate, vv1 = a < 3 ? v1(a) : yaw_rate;
      // Hermite cubic in local time.
      coef(c, k, a, 0) = x0;
      coef(c, k, a, 1) = v0;
      coef(c, k, a, 2) = (3.0 * (x1 - x0) / h - 2.0 * v0 - vv1) / h;
      coef(c, k, a, 3) = (2.0 * (x0 - x1) / h + v0 + vv1) / (h * h);
    }
    p = p1;
    v = v1;
    yaw += h * yaw_rate;
  }
  return manreg::Trajectory::piecewise_polynomial(d, c, false);
}

// Rise from rest on the ground to a hover `height` m up over `rise_time` (a septic
// rest-to-rest profile, or a slow creep if `creep`), then hover for `hover_time`; the hover
// piece carries rounding-size coefficients like a file's.
inline manreg::Trajectory take_off(double height, double rise_time, double hover_time,
                                   double noise = 1e-7) {
  std::vector<double> c(static_cast<std::size_t>(2 * manreg::Trajectory::kChannels * kC), 0.0);
  const double T = rise_time;
  // s(u) = 35 u^4 - 84 u^5 + 70 u^6 - 20 u^7, u = t / T: rest to rest.
  const double s4 = 35.0, s5 = -84.0, s6 = 70.0, s7 = -20.0;
  coef(c, 0, 0, 0) = 0.3;
  coef(c, 0, 1, 0) = -0.2;
  coef(c, 0, 2, 4) = -height * s4 / std::pow(T, 4);
  coef(c, 0, 2, 5) = -height * s5 / std::pow(T, 5);
  coef(c, 0, 2, 6) = -height * s6 / std::pow(T, 6);
  coef(c, 0, 2, 7) = -height * s7 / std::pow(T, 7);
  coef(c, 1, 0, 0) = 0.3;
  coef(c, 1, 1, 0) = -0.2;
  coef(c, 1, 2, 0) = -height;
  for (int a = 0; a < 3; ++a)
    for (int k = 1; k <= 3; ++k)
      coef(c, 1, a, k) = noise * uniform(-1, 1) / std::pow(hover_time, k);
  return manreg::Trajectory::piecewise_polynomial({rise_time, hover_time}, c, false);
}

// A quintic spline through random waypoints 0.4-1 s apart, Crazyflie-sized (a few metres,
// up to ~1.5 m/s), yaw wandering through +-pi.
inline manreg::Trajectory random_polynomial(int waypoints) {
  std::vector<double> t(waypoints), psi(waypoints);
  std::vector<manreg::Vec3> p(waypoints);
  double time = 0.0, yaw = uniform(-3, 3);
  for (int i = 0; i < waypoints; ++i) {
    t[i] = time;
    p[i] = uniform3(-1.5, 1.5);
    p[i](2) = uniform(-2.0, -0.3);
    psi[i] = yaw;
    time += uniform(0.8, 2.0);
    yaw += uniform(-1.0, 1.0);
  }
  return manreg::Trajectory::from_samples(t, p, psi);
}

inline std::vector<std::string> crazyswarm_files() {
  std::vector<std::string> out;
  for (const auto& e : std::filesystem::directory_iterator(data_dir()))
    if (e.path().extension() == ".csv") out.push_back(e.path().string());
  std::sort(out.begin(), out.end());
  return out;
}

inline manreg::Mat7 random_lyapunov_metric() {
  manreg::Gains g;
  for (int i = 0; i < 3; ++i) {
    g.kp[i] = uniform(1.0, 40.0);
    g.kd[i] = uniform(1.0, 15.0);
  }
  g.ki.setZero();
  g.kpsi = uniform(0.5, 5.0);
  return manreg::lyapunov_metric(g).P_z;
}

}  // namespace manreg_test
