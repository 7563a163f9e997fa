// The branch hysteresis (ProjectorOptions::hysteresis_cost) in the warm certificate: a warm
// answer keeps its branch beside another part of the curve as close, as the global search
// with its hint does, and never costs more than the true minimum plus the hysteresis.
#include <doctest/doctest.h>

#include <cmath>
#include <limits>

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
  const Trajectory traj = Trajectory::from_crazyswarm_csv(
      manreg_test::data_dir() +
          "/crazyswarm2__crazyflie_examples__crazyflie_examples__data__figure8.csv",
      Vec3(0, 0, -1));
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
