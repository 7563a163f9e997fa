// The warm projection where one step moves pi far: the bracket moves on along a slow curve,
// and the branch hysteresis (ProjectorOptions::hysteresis_cost) in the warm certificate lets
// an answer keep its branch beside another part of the curve as close, as the global search
// with its hint does, never costing more than the true minimum plus the hysteresis.
#include <doctest/doctest.h>

#include <cmath>
#include <limits>
#include <random>

#include "manreg/gains.hpp"
#include "manreg/projection.hpp"
#include "test_support.hpp"

using namespace manreg;

namespace {

// min over 40,001 samples of [from, T] of ||z - z_d(s)||_P^2, and where.
double dense_min(const Projector& p, const Vec7& z, double from = 0.0, double* where = nullptr) {
  const double T = p.trajectory().duration();
  double best = std::numeric_limits<double>::infinity();
  for (int i = 0; i <= 40000; ++i) {
    const double s = from + (T - from) * i / 40000.0;
    const double c = p.cost(z, s);
    if (c < best) {
      best = c;
      if (where) *where = s;
    }
  }
  return best;
}

}  // namespace

TEST_CASE("a warm answer at the rest where a maneuver ends and started keeps its branch") {
  // The Crazyswarm figure8 starts and ends at rest at one point: a hover there is as close to
  // tau = 0 as to tau = T. Without the hysteresis in the warm certificate every such step
  // fell back to the global search.
  const Trajectory traj = manreg_test::crazyswarm_figure8();
  const Mat7 P = lyapunov_metric(Gains::crazyflie_pd()).P_z;
  ProjectorOptions options;
  options.hysteresis_cost = 0.05 * 0.05 * P.diagonal().head<3>().minCoeff();  // 5 cm
  const Projector with(traj, P, options);
  const Projector without(traj, P);
  const double T = traj.duration();
  int held = 0, fell_back_without = 0;
  for (int k = 0; k < 200; ++k) {
    Vec7 z = traj.state(T);
    z.head<3>() += manreg_test::uniform3(-0.01, 0.01);
    z.segment<3>(3) += manreg_test::uniform3(-0.005, 0.005);
    // The last answer of a warm chain on the end's branch: near the end's own minimum.
    double end_branch = T;
    dense_min(with, z, T - 0.5, &end_branch);
    const double tau_prev = std::min(end_branch + manreg_test::uniform(-0.005, 0.005), T);
    const ProjectionResult r = with.project_warm(z, tau_prev);
    const double best = dense_min(with, z);
    // Never worse than the minimum by more than the hysteresis (and the search tolerance).
    CHECK(r.cost <= best + options.hysteresis_cost + 1e-12 * best + 1e-15);
    CHECK(std::abs(r.cost - with.cost(z, r.tau)) <= 1e-15);
    held += r.status != ProjectionStatus::fell_back_to_global && r.tau > T - 0.5;
    // Without the hysteresis the start competes as the strict minimum it may be.
    const ProjectionResult plain = without.project_warm(z, tau_prev);
    CHECK(plain.cost <= best * (1.0 + 1e-9) + 1e-15);
    fell_back_without += plain.status == ProjectionStatus::fell_back_to_global;
  }
  // 195 of 200 (the others: warm from T itself, where the flat end's Newton fails).
  CHECK(held >= 190);
  CHECK(fell_back_without > 0);
}

TEST_CASE("on a slow curve the warm bracket moves on to a minimum beyond its edge") {
  // The paper's circle, 0.25 m at 0.1 m/s: a 2 cm/s velocity error moves pi by up to a few
  // tenths of a second, past the 0.05 s window. Every answer is the dense minimum's, and
  // within three windows of tau_prev none falls back to the global search.
  const Trajectory circle = Trajectory::circle(Vec3(0, 0, -1), 0.25, 0.1);
  const Mat7 P = lyapunov_metric(Gains::crazyflie()).P_z;
  const Projector projector(circle, P);
  const double T = circle.duration();
  const double window = std::max(4.0 * projector.table_spacing(), 0.05);
  int fell_back = 0;
  for (int k = 0; k < 400; ++k) {
    const double tau = manreg_test::uniform(0.0, T);
    Vec7 z = circle.state(tau);
    z.head<3>() += manreg_test::uniform3(-0.002, 0.002);
    z.segment<3>(3) += manreg_test::uniform3(-0.02, 0.02);
    double at = 0.0;
    const double best = dense_min(projector, z, 0.0, &at);
    // tau_prev 1.2 to 3 windows from the dense minimum, either way round.
    const double lead = (k % 2 ? 1.0 : -1.0) * window * manreg_test::uniform(1.2, 3.0);
    const ProjectionResult r = projector.project_warm(z, at + lead);
    CHECK(r.cost <= best * (1.0 + 1e-9) + 1e-15);
    fell_back += r.status == ProjectionStatus::fell_back_to_global;
  }
  CHECK(fell_back <= 4);
}

TEST_CASE("a warm clamp where the curve stands still at its end is not taken on trust") {
  // At a rest end z_d' = 0: every query is critical there (g = 0, KKT holds), so the clamp
  // says nothing of a lower minimum just inside, which a vehicle moving off the rest point
  // makes. The figure8 starts and ends at rest; queries near z_d(s), s a few tenths of a
  // second from either end, warm from anywhere near that end, against the dense minimum.
  const Trajectory traj = manreg_test::crazyswarm_figure8();
  const Mat7 P = lyapunov_metric(Gains::crazyflie_pd()).P_z;
  const double T = traj.duration();
  std::mt19937_64 gen(20261222);
  auto uniform = [&](double lo, double hi) {
    return std::uniform_real_distribution<double>(lo, hi)(gen);
  };
  for (const int table : {128, 0}) {
    ProjectorOptions options;
    if (table > 0) options.table_size = table;
    const Projector projector(traj, P, options);
    int wrong = 0, interior = 0;
    for (int k = 0; k < 300; ++k) {
      const bool at_start = k % 2 == 0;
      const double s = uniform(0.0, 0.25);
      Vec7 z = traj.state(at_start ? s : T - s);
      for (int i = 0; i < 3; ++i) z[i] += uniform(-0.03, 0.03);
      for (int i = 3; i < 6; ++i) z[i] += uniform(-0.02, 0.02);
      double at = 0.0;
      const double best = dense_min(projector, z, 0.0, &at);
      interior += at > 1e-3 && at < T - 1e-3;
      const double prev = k % 3 == 0 ? 0.0 : uniform(0.0, 0.2);  // a third from the end itself
      const ProjectionResult r = projector.project_warm(z, at_start ? prev : T - prev);
      const double z_norm = z.dot(P * z);
      const bool ok = r.cost <= best * (1.0 + 1e-9) + 1e-15 * (1.0 + z_norm);
      wrong += !ok;
      CHECK_MESSAGE(ok, "table ", table, " s ", s, " prev ", prev, " tau ", r.tau, " cost ", r.cost,
                    " dense ", best, " at ", at);
    }
    CHECK(wrong == 0);
    CHECK(interior > 50);  // the family does move pi off the rest points
  }
}
