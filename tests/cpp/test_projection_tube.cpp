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

#include "branch_and_bound.hpp"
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

TEST_CASE(
    "projection_tube: no curve point of a competitor span is closer than its capsule test says "
    "(dense search)") {
  // The capsules of the aligned spans of 1 to 16 table blocks (BranchAndBound::capsule_near,
  // Tube::certify's first check): a span is excluded for a reach only if every point of its
  // curve is at least that far. Against the cost written here, on many points of the span:
  // the dense minimum is at least the true one, so the test must call the span near for any
  // reach above its square root. Curves with knots and rest ends (the figure8), a yaw that
  // turns (laps_yaw) and a periodic one; states near the span's curve, where the bound is
  // tight, and farther out.
  struct Case {
    std::string name;
    Trajectory t;
  };
  std::vector<Case> cases;
  cases.push_back(
      {"figure8", Trajectory::from_crazyswarm_csv(
                      manreg_test::data_dir() +
                      "/crazyswarm2__crazyflie_examples__crazyflie_examples__data__figure8.csv")});
  cases.push_back({"laps_yaw", manreg_test::helix(4, 0.4, 1.5, 0.002, 2.0)});
  cases.push_back({"lemniscate", Trajectory::lemniscate(Vec3(0, 0, -1), 1.5, 1.0, 8.0, 0.5)});
  cases.push_back({"take_off", manreg_test::take_off(1.0, 2.0, 2.0, 0.0)});
  const Mat7 P = manreg::lyapunov_metric(manreg::Gains{}).P_z;
  const Eigen::LLT<Mat7> llt(P);
  const Mat7 W = llt.matrixU();
  using manreg::projection::BranchAndBound;
  using manreg::projection::Table;
  for (const Case& k : cases) {
    for (const int table_size : {128, 2000}) {
      ProjectorOptions o;
      o.table_size = table_size;
      const Projector p(k.t, P, o);
      const int N = p.table_size();
      const bool periodic = k.t.periodic();
      const int intervals = periodic ? N : N - 1;
      const int blocks = (N + 15) / 16;
      const double T = k.t.duration();
      auto tau_of = [&](int i) { return !periodic && i >= N - 1 ? T : i * p.table_spacing(); };
      int spans = 0, tight = 0;
      for (int draw = 0; draw < 400; ++draw) {
        const int level = draw % manreg::projection::kCapsuleLevels;
        if ((blocks >> level) == 0) continue;
        const int n = static_cast<int>(manreg_test::uniform(0.0, (blocks >> level) - 1e-9));
        const int i0 = (n << level) * 16;
        const int i1 = std::min(((n + 1) << level) * 16, intervals);
        if (i0 >= i1) continue;
        const double t0 = tau_of(i0), t1 = tau_of(i1);
        // A state near a point of the span (a tenth of the draws farther out).
        const double at = manreg_test::uniform(t0, t1);
        const double scale = draw % 10 == 0 ? 1.0 : 0.05;
        const Vec7 z = state_near(k.t, W, at, scale * scale, 0.01, 1.0);
        double lowest_cost = std::numeric_limits<double>::infinity();
        const int dense = 200 * (i1 - i0);
        for (int i = 0; i <= dense; ++i) {
          const double tau = t0 + (t1 - t0) * i / dense;
          lowest_cost = std::min(lowest_cost, dense_cost(k.t, P, z, std::min(tau, T)));
          // The one-sided limit before a sample (a knot there belongs to the span before).
          if (i > 0)
            lowest_cost = std::min(lowest_cost, dense_cost(k.t, P, z, std::nextafter(tau, -1.0)));
        }
        const Table::Query q = Table::prepare(p, z);
        const double reach = std::sqrt(lowest_cost);
        CAPTURE(k.name);
        CAPTURE(table_size);
        CAPTURE(level);
        CAPTURE(n);
        CAPTURE(draw);
        CAPTURE(lowest_cost);
        CHECK(BranchAndBound::capsule_near(p, q, level, n, reach * (1.0 + 1e-9) + 1e-300));
        // The two-lane version agrees with the one-lane one.
        const int ls[2] = {level, 0}, ns[2] = {n, std::min(n << level, blocks - 1)};
        bool near[2];
        BranchAndBound::capsules_near(p, q, ls, ns, reach * 0.9, near);
        CHECK(near[0] == BranchAndBound::capsule_near(p, q, level, n, reach * 0.9));
        CHECK(near[1] == BranchAndBound::capsule_near(p, q, 0, ns[1], reach * 0.9));
        ++spans;
        // Not vacuous: on the fine table many spans are excluded at half their distance.
        if (!BranchAndBound::capsule_near(p, q, level, n, reach * 0.5)) ++tight;
      }
      CAPTURE(k.name);
      CAPTURE(table_size);
      MESSAGE(k.name << " (" << table_size << " samples): " << spans << " spans, " << tight
                     << " excluded at half their distance");
      CHECK(spans >= 300);
      if (table_size == 2000) CHECK(tight >= spans / 4);
    }
  }
}

TEST_CASE(
    "projection_tube: a warm answer in the competitor tube that a competitor block beats "
    "falls back to the global minimum") {
  // The figure8 leaves and comes back to its rest point along nearby paths: a state between
  // the start branch (tau near 0.35) and the end branch (near 7.0), nearer the end, has a
  // local minimum on the start branch inside the competitor tube there (above the local
  // tube's bound) that is not the global one. Only the check of the competitor blocks
  // against the query sends it to the global search; accepted on the tube's bound alone,
  // the warm answer would be the start branch's.
  const Trajectory t = Trajectory::from_crazyswarm_csv(
      manreg_test::data_dir() +
      "/crazyswarm2__crazyflie_examples__crazyflie_examples__data__figure8.csv");
  const Mat7 P = manreg::lyapunov_metric(manreg::Gains{}).P_z;
  const Projector p(t, P);
  int cases = 0;
  for (int draw = 0; draw < 400 && cases < 40; ++draw) {
    const double ts = manreg_test::uniform(0.30, 0.46), te = manreg_test::uniform(6.9, 7.1);
    const double w = manreg_test::uniform(0.3, 0.5);
    Vec7 z = t.state(te) + w * (t.state(ts) - t.state(te));
    z.head<3>() += manreg_test::uniform3(-0.005, 0.005);
    const std::vector<Minimum> minima = dense_minima(t, P, z, 40000);
    const double best = lowest(minima);
    for (const Minimum& m : minima) {
      if (!(m.tau > 0.2 && m.tau < 0.6)) continue;  // the start branch's
      // Inside the competitor tube, outside the local one, and beaten by a margin.
      if (!(m.cost > Tube::far_cost_at(p, m.tau) && m.cost <= Tube::competitor_cost_at(p, m.tau)))
        continue;
      if (!(m.cost > best * (1.0 + 1e-3))) continue;
      ++cases;
      const manreg::ProjectionResult r = p.project_warm(z, m.tau);
      CAPTURE(draw);
      CAPTURE(m.tau);
      CAPTURE(m.cost);
      CAPTURE(best);
      CAPTURE(r.tau);
      CHECK(r.status == ProjectionStatus::fell_back_to_global);
      CHECK(r.cost <= best * (1.0 + 1e-9) + 1e-15 * (1.0 + z.dot(P * z)));
    }
  }
  MESSAGE(cases << " start-branch minima beaten in their competitor blocks");
  CHECK(cases >= 10);
}
