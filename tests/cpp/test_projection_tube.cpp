// The uniqueness tube (cpp/control/src/projection_tube.hpp) against a dense search written
// here: a strict local minimum whose cost is below the tube's bound at its tau must be the
// global minimum, on curves that come back near themselves (a crossing lemniscate, a helix of
// close laps, a finite turn, real data with knots); and so must one that the second
// certificate (Tube::certify: the competitor blocks checked against the query) accepts.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Cholesky>

#include "manreg/gains.hpp"
#include "manreg/projection.hpp"
#include "projection_families.hpp"
#include "projection_refine.hpp"
#include "projection_tube.hpp"
#include "test_support.hpp"

using manreg::kPi;
using manreg::Mat7;
using manreg::ProjectionStatus;
using manreg::Projector;
using manreg::ProjectorOptions;
using manreg::Trajectory;
using manreg::Vec3;
using manreg::Vec7;
using manreg::projection::Tube;

namespace {

double dense_cost(const Trajectory& t, const Mat7& P, const Vec7& z, double tau) {
  Vec7 e = z - t.state(tau);
  e(6) = std::remainder(e(6), 2.0 * kPi);
  return e.dot(P * e);
}

struct Minimum {
  double tau, cost;
};

// Every local minimum of the cost sampled at n points, refined by golden section between
// its neighbours.
std::vector<Minimum> dense_minima(const Trajectory& t, const Mat7& P, const Vec7& z, int n) {
  const bool periodic = t.periodic();
  const double T = t.duration();
  const double h = periodic ? T / n : T / (n - 1);
  std::vector<double> c(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i)
    c[static_cast<std::size_t>(i)] = dense_cost(t, P, z, std::min(i * h, T));
  std::vector<Minimum> out;
  const double inf = std::numeric_limits<double>::infinity();
  for (int i = 0; i < n; ++i) {
    const double left = i > 0 ? c[static_cast<std::size_t>(i - 1)] : periodic ? c.back() : inf;
    const double right = i + 1 < n  ? c[static_cast<std::size_t>(i + 1)]
                         : periodic ? c.front()
                                    : inf;
    const double ci = c[static_cast<std::size_t>(i)];
    if (!(ci <= left && ci < right)) continue;
    double a = i * h - h, b = i * h + h;
    if (!periodic) {
      a = std::max(a, 0.0);
      b = std::min(b, T);
    }
    const double g = 0.5 * (std::sqrt(5.0) - 1.0);
    double x1 = b - g * (b - a), x2 = a + g * (b - a);
    double f1 = dense_cost(t, P, z, x1), f2 = dense_cost(t, P, z, x2);
    for (int it = 0; it < 80; ++it) {
      if (f1 < f2) {
        b = x2;
        x2 = x1;
        f2 = f1;
        x1 = b - g * (b - a);
        f1 = dense_cost(t, P, z, x1);
      } else {
        a = x1;
        x1 = x2;
        f1 = f2;
        x2 = a + g * (b - a);
        f2 = dense_cost(t, P, z, x2);
      }
    }
    const double tau = 0.5 * (a + b);
    out.push_back({tau, std::min({dense_cost(t, P, z, tau), ci})});
  }
  return out;
}

// A state at a chosen P-distance from z_d(tau0): a random whitened direction times
// sqrt(bound) (0.3 where the bound is 0 or infinite) times a factor in [lo, hi]; W is P's
// upper Cholesky factor.
Vec7 state_near(const Trajectory& t, const Mat7& W, double tau0, double bound, double lo,
                double hi) {
  const double radius = std::isfinite(bound) && bound > 0.0 ? std::sqrt(bound) : 0.3;
  Vec7 u;
  for (int i = 0; i < 7; ++i) u(i) = manreg_test::uniform(-1.0, 1.0);
  u.normalize();
  return t.state(tau0) +
         W.triangularView<Eigen::Upper>().solve(u * radius * manreg_test::uniform(lo, hi));
}

// The lowest cost among the dense search's minima.
double lowest(const std::vector<Minimum>& minima) {
  double best = minima.front().cost;
  for (const Minimum& m : minima) best = std::min(best, m.cost);
  return best;
}

Trajectory helix(int laps, double rise_per_lap) {
  std::vector<double> times;
  std::vector<Vec3> points;
  const int per_lap = 40;
  for (int i = 0; i <= laps * per_lap; ++i) {
    const double a = 2.0 * kPi * i / per_lap;
    times.push_back(a / 2.0);  // 1 m/s on a 0.5 m radius
    points.push_back(
        Vec3(0.5 * std::cos(a), 0.5 * std::sin(a), -1.0 - rise_per_lap * a / (2.0 * kPi)));
  }
  return Trajectory::from_samples(times, points);
}

}  // namespace

TEST_CASE(
    "projection_tube: a local minimum below the tube's bound is the global minimum (dense "
    "search)") {
  struct Case {
    std::string name;
    Trajectory t;
  };
  std::vector<Case> cases;
  cases.push_back({"lemniscate", Trajectory::lemniscate(Vec3(0, 0, -1), 1.5, 1.0, 8.0, 0.5)});
  cases.push_back({"helix", helix(3, 0.15)});
  cases.push_back(
      {"turn", Trajectory::turn(Vec3(0, 0, -1), 0.0, 2.5, 1.0, 2.0, 2.5, 0.4, 1.0, 0.1)});
  cases.push_back(
      {"figure8", Trajectory::from_crazyswarm_csv(
                      manreg_test::data_dir() +
                      "/crazyswarm2__crazyflie_examples__crazyflie_examples__data__figure8.csv")});
  const Mat7 P = manreg::lyapunov_metric(manreg::Gains{}).P_z;
  const Eigen::LLT<Mat7> llt(P);
  const Mat7 W = llt.matrixU();
  for (const Case& k : cases) {
    ProjectorOptions o;
    o.table_size = 2000;
    const Projector p(k.t, P, o);
    int certified = 0;
    for (int draw = 0; draw < 150; ++draw) {
      // Within 0.2 to 2 times the tube's radius at tau0 (half inside, half outside).
      const double tau0 = manreg_test::uniform(0.0, k.t.duration());
      const Vec7 z = state_near(k.t, W, tau0, Tube::far_cost_at(p, tau0), 0.2, 2.0);
      const std::vector<Minimum> minima = dense_minima(k.t, P, z, 40000);
      REQUIRE(!minima.empty());
      const double best = lowest(minima);
      for (const Minimum& m : minima) {
        if (!(m.cost < Tube::far_cost_at(p, m.tau))) continue;
        ++certified;
        CAPTURE(k.name);
        CAPTURE(draw);
        CAPTURE(m.tau);
        CHECK(m.cost <= best + 1e-12 * (1.0 + best));
      }
    }
    // The certificate is used, not vacuous: most draws near the curve have one.
    CAPTURE(k.name);
    CHECK(certified >= 50);
  }
}

TEST_CASE(
    "projection_tube: on a circle the tube and the local bounds are its radius in the P-metric") {
  const Mat7 P = Mat7::Identity();
  const Projector p(Trajectory::circle(Vec3(0, 0, -1), 0.8, 1.0, 0.0), P);
  const manreg::UniquenessTube tube = p.uniqueness_tube();
  // A circle of radius r at speed v has, in z = [p; v; psi], position radius r and velocity
  // radius v (same angle): a circle of radius sqrt(r^2 + v^2) in R^6.
  CHECK(tube.rho_local == doctest::Approx(std::sqrt(0.8 * 0.8 + 1.0)).epsilon(1e-6));
  CHECK(tube.c_star <= tube.rho_local * tube.rho_local * (1.0 + 1e-12));
  // On a circle the local bound is the radius itself: the centre is equidistant.
  for (double tau : {0.0, 0.7, 2.1, 4.4}) {
    CHECK(Tube::far_cost_at(p, tau) <= (0.64 + 1.0) * (1.0 + 1e-9));
    CHECK(Tube::far_cost_at(p, tau) >= 0.5 * (0.64 + 1.0));
  }
}

TEST_CASE(
    "projection_tube: a warm answer the second certificate (competitor blocks, the window) "
    "accepts is the global minimum (dense search)") {
  struct Case {
    std::string name;
    Trajectory t;
  };
  std::vector<Case> cases;
  // Laps 1 mm apart: the competitor blocks hold the neighbouring laps' critical points.
  cases.push_back({"laps", manreg_test::helix(3, 0.5, 1.0, 0.001)});
  cases.push_back({"laps_yaw", manreg_test::helix(4, 0.4, 1.5, 0.002, 2.0)});
  cases.push_back({"lemniscate", Trajectory::lemniscate(Vec3(0, 0, -1), 1.5, 1.0, 8.0, 0.5)});
  cases.push_back(
      {"turn", Trajectory::turn(Vec3(0, 0, -1), 0.0, 2.5, 1.0, 2.0, 2.5, 0.4, 1.0, 0.1)});
  // At rest at the same point at both ends: the end's branch competes with the start's.
  cases.push_back(
      {"figure8", Trajectory::from_crazyswarm_csv(
                      manreg_test::data_dir() +
                      "/crazyswarm2__crazyflie_examples__crazyflie_examples__data__figure8.csv")});
  cases.push_back({"take_off", manreg_test::take_off(1.0, 2.0, 2.0, 0.0)});
  const Mat7 P = manreg::lyapunov_metric(manreg::Gains{}).P_z;
  const Eigen::LLT<Mat7> llt(P);
  const Mat7 W = llt.matrixU();
  for (const Case& k : cases) {
    ProjectorOptions o;
    o.table_size = 2000;
    const Projector p(k.t, P, o);
    const double T = k.t.duration();
    int second = 0, checked = 0;
    const int draws = k.name.rfind("laps", 0) == 0 ? 400 : 150;
    for (int draw = 0; draw < draws; ++draw) {
      // Near the curve at a random tau (a quarter of the draws at an end, where a finite
      // maneuver rests), at up to twice the competitor radius there.
      double tau0 = manreg_test::uniform(0.0, T);
      if (draw % 4 == 0)
        tau0 =
            draw % 8 == 0 ? manreg_test::uniform(0.0, 0.05 * T) : manreg_test::uniform(0.95 * T, T);
      const Vec7 z = state_near(k.t, W, tau0, Tube::competitor_cost_at(p, tau0), 0.05, 2.0);
      const std::vector<Minimum> minima = dense_minima(k.t, P, z, 40000);
      REQUIRE(!minima.empty());
      const double best = lowest(minima);
      for (const Minimum& m : minima) {
        // The warm path from the minimum itself: what it accepts without a global search
        // (the tube, the knots beside it, or the second certificate) must be the global one.
        const manreg::ProjectionResult r = p.project_warm(z, m.tau);
        if (r.status == ProjectionStatus::fell_back_to_global ||
            r.status == ProjectionStatus::not_converged)
          continue;
        ++checked;
        if (!(r.cost <= Tube::far_cost_at(p, r.tau))) ++second;
        CAPTURE(k.name);
        CAPTURE(draw);
        CAPTURE(m.tau);
        CAPTURE(r.tau);
        CHECK(r.cost <= best + 1e-9 * best + 1e-15 * (1.0 + z.dot(P * z)));
      }
    }
    CAPTURE(k.name);
    MESSAGE(k.name << ": " << checked << " certified minima, " << second
                   << " by the second certificate");
    CHECK(checked >= 50);
  }
}

TEST_CASE(
    "projection_tube: the window at an end where the cost rises into the maneuver holds no "
    "lower point (dense search), also where the cost's curvature there is negative") {
  // The figure8 and a take-off end nearly at rest: at T the slope g is small and H can be
  // below 0, so the window comes from the slope alone.
  std::vector<Trajectory> curves;
  curves.push_back(Trajectory::from_crazyswarm_csv(
      manreg_test::data_dir() +
      "/crazyswarm2__crazyflie_examples__crazyflie_examples__data__figure8.csv"));
  curves.push_back(manreg_test::take_off(1.0, 2.0, 2.0, 1e-6));
  const Mat7 P = manreg::lyapunov_metric(manreg::Gains{}).P_z;
  int windows = 0, concave = 0;
  for (const Trajectory& t : curves) {
    const Projector p(t, P);
    const double T = t.duration();
    for (int draw = 0; draw < 300; ++draw) {
      const bool at_end = draw % 2 == 0;
      const double tau = at_end ? T : 0.0;
      Vec7 z = t.state(tau);
      z.head<3>() += manreg_test::uniform3(-0.1, 0.1);
      z.segment<3>(3) += manreg_test::uniform3(-0.05, 0.05);
      z(6) += manreg_test::uniform(-0.3, 0.3);
      manreg::projection::Solve r;
      manreg::projection::Refine::evaluate(p, z, tau, r.p);
      // Only an end the cost falls into is a KKT point.
      if (at_end ? !(r.p.g < 0.0) : !(r.p.g > 0.0)) continue;
      r.status = at_end ? ProjectionStatus::clamped_end : ProjectionStatus::clamped_start;
      double a = 0.0, b = 0.0;
      Tube::window(p, r, a, b);
      if (!(b > a)) continue;
      ++windows;
      if (!(r.p.H > 0.0)) ++concave;
      CHECK(a >= 0.0);
      CHECK(b <= T);
      CHECK((at_end ? b == T : a == 0.0));
      const double floor = r.p.cost - 1e-12 * r.p.cost - 1e-15 * (1.0 + z.dot(P * z));
      double lowest_cost = r.p.cost;
      for (int i = 0; i <= 4000; ++i)
        lowest_cost = std::min(lowest_cost, dense_cost(t, P, z, a + (b - a) * i / 4000.0));
      CAPTURE(draw);
      CAPTURE(a);
      CAPTURE(b);
      CHECK(lowest_cost >= floor);
    }
  }
  MESSAGE(windows << " end windows, " << concave << " with H <= 0 at the end");
  CHECK(windows >= 100);
  CHECK(concave >= 10);  // the slope alone gives them (none before)
}
