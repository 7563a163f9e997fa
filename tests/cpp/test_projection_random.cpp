// Randomized projection check against the certified oracle (projection_oracle.hpp). The
// number of queries is MANREG_RANDOM_CASES (default 3000), the seed MANREG_RANDOM_SEED;
// the long mode is the same test with millions of cases:
//   MANREG_RANDOM_CASES=10000000 manreg_tests -tc='*randomized*'
// A failure prints its trajectory; MANREG_RANDOM_TRAJECTORY=k (same seed and cases) replays
// that trajectory alone, MANREG_RANDOM_DEBUG=1 prints the cost along the way to the oracle's.
// Families: near-overlapping laps, crossings, yaw kinks, knot jumps, plateaus, random
// Crazyflie-like polynomials, every bundled Crazyswarm file; modes global, warm chains,
// adversarial warm starts and after. Prints the worst excess over the oracle.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include "manreg/gains.hpp"
#include "manreg/projection.hpp"
#include "manreg/trajectory.hpp"
#include "projection_families.hpp"
#include "projection_oracle.hpp"
#include "test_support.hpp"

using manreg::kPi;
using manreg::Mat7;
using manreg::ProjectionResult;
using manreg::ProjectionStatus;
using manreg::Projector;
using manreg::ProjectorOptions;
using manreg::Trajectory;
using manreg::Vec3;
using manreg::Vec7;
using manreg_test::uniform;
using manreg_test::uniform3;

namespace {

long env_long(const char* name, long fallback) {
  const char* v = std::getenv(name);
  return v != nullptr && *v != '\0' ? std::strtol(v, nullptr, 10) : fallback;
}

struct Family {
  std::string name;
  Trajectory trajectory;
};

// One trajectory of family `kind` (0-6); files cycle through the bundled Crazyswarm set.
Family make_family(int kind, int index, const std::vector<std::string>& files) {
  switch (kind) {
    case 0:
      return {"laps",
              manreg_test::helix(static_cast<int>(uniform(2, 6.99)), uniform(0.3, 1.0),
                                 uniform(0.5, 2.0), uniform(0.0005, 0.003), uniform(-3, 3))};
    case 1:
      if (index % 2 == 0)
        return {"crossing",
                Trajectory::lemniscate(uniform3(-1, 1), uniform(0.5, 2.0), uniform(0.3, 1.5),
                                       uniform(4.0, 12.0), uniform(-3, 3))};
      return {"crossing",
              Trajectory::from_crazyswarm_csv(
                  manreg_test::data_dir() +
                  "/crazyswarm2__crazyflie_examples__crazyflie_examples__data__figure8.csv")};
    case 2:
      return {"yaw_kink", manreg_test::yaw_ramp(uniform(2.0, 25.0), uniform(0.2, 1.5),
                                                uniform(-3, 3), uniform(-0.5, 0.5))};
    case 3:
      return {"knot_jump", manreg_test::jumpy_polynomial(static_cast<int>(uniform(3, 12.99)),
                                                         uniform(1e-6, 3e-5), uniform(0.3, 1.0))};
    case 4:
      return {"plateau", manreg_test::take_off(uniform(0.3, 1.5), uniform(1.0, 3.0),
                                               uniform(1.0, 4.0), uniform(0.0, 1e-6))};
    case 5:
      return {"random_polynomial",
              manreg_test::random_polynomial(static_cast<int>(uniform(6, 14.99)))};
    default:
      return {"crazyswarm",
              Trajectory::from_crazyswarm_csv(files[static_cast<std::size_t>(index) % files.size()],
                                              Vec3::Zero(), INFINITY)};
  }
}

Vec7 query_near(const Trajectory& t, double tau, double scale) {
  Vec7 z = t.state(tau);
  z.head<3>() += scale * uniform3(-1, 1);
  z.segment<3>(3) += scale * uniform3(-1, 1);
  const double u = uniform(0, 1);
  z(6) += u < 0.2 ? kPi + uniform(-0.05, 0.05) : uniform(-kPi, kPi) * std::min(1.0, 4.0 * scale);
  return z;
}

struct Tally {
  long queries = 0, failures = 0, capped = 0, oracle_cells = 0;
  double worst_excess = 0.0;  // (cost - oracle) / tolerance
  std::string worst;
};

}  // namespace

TEST_CASE("randomized projection against the certified oracle") {
  const long cases = env_long("MANREG_RANDOM_CASES", 3000);
  const long seed = env_long("MANREG_RANDOM_SEED", 9);
  // Each trajectory draws from its own seed, so that one (MANREG_RANDOM_TRAJECTORY, with the
  // same seed and cases) replays alone.
  const long only = env_long("MANREG_RANDOM_TRAJECTORY", -1);
  const std::vector<std::string> files = manreg_test::crazyswarm_files();
  REQUIRE(!files.empty());
  // Queries per trajectory: enough to amortize the oracle's and projector's set-up.
  const long per_trajectory = cases >= 100000 ? 400 : 25;
  // Oracle grid cells per trajectory (its bounds certify any size; more cells, fewer refined).
  const int cells = static_cast<int>(env_long("MANREG_RANDOM_CELLS", 6000));
  Tally all;
  std::vector<Tally> by_family(7);
  const char* names[7] = {"laps",    "crossing",          "yaw_kink",  "knot_jump",
                          "plateau", "random_polynomial", "crazyswarm"};
  long done = 0;
  for (int trajectory = only >= 0 ? static_cast<int>(only) : 0; done < cases; ++trajectory) {
    if (only >= 0 && trajectory != only) break;
    manreg_test::rng().seed(static_cast<unsigned long>(seed) * 1000003UL +
                            static_cast<unsigned long>(trajectory));
    const int kind = trajectory % 7;
    const Family fam = make_family(kind, trajectory / 7, files);
    const Trajectory& t = fam.trajectory;
    const Mat7 P = trajectory % 3 == 0 ? manreg::lyapunov_metric(manreg::Gains{}).P_z
                                       : manreg_test::random_lyapunov_metric();
    ProjectorOptions o;
    if (trajectory % 11 == 5) o.table_size = 8 + static_cast<int>(uniform(0, 24));
    const Projector proj(t, P, o);
    const double T = t.duration();
    const manreg_test::CertifiedOracle oracle(t, P, cells);
    Tally& fam_tally = by_family[static_cast<std::size_t>(kind)];
    double tau_chain = uniform(0.0, T);
    Vec7 z_chain = query_near(t, tau_chain, 0.02);
    double warm_tau = proj.project_global(z_chain).tau;
    for (long k = 0; k < per_trajectory && done < cases; ++k) {
      const int mode = static_cast<int>(k % 4);  // global, warm chain, adversarial warm, after
      const double scales[4] = {0.002, 0.02, 0.2, 1.0};
      Vec7 z;
      double floor = 0.0, start = NAN;  // project_after's floor, project_warm's tau_prev
      ProjectionResult got;
      if (mode == 1) {
        tau_chain += 0.01;
        if (!t.periodic() && tau_chain > T) tau_chain = 0.0;
        z_chain = query_near(t, tau_chain, 0.01);
        z = z_chain;
        start = warm_tau;
        got = proj.project_warm(z, start);
        warm_tau = got.tau;
      } else {
        z = query_near(t, uniform(0.0, T), scales[static_cast<std::size_t>(k / 4 % 4)]);
        if (mode == 0) {
          got = proj.project_global(z);
        } else if (mode == 2) {
          start = uniform(-0.1 * T, 1.1 * T);
          got = proj.project_warm(z, start);
        } else if (!t.periodic()) {
          floor = uniform(0.0, T);
          got = proj.project_after(z, floor);
        } else {
          got = proj.project_global(z, uniform(0.0, T));
        }
      }
      ++done;
      if (cases >= 1000000 && done % 100000 == 0)
        std::fprintf(stderr, "%ld queries, %ld failures, %ld capped, worst excess %g\n", done,
                     all.failures, all.capped, all.worst_excess);
      const manreg_test::CertifiedMin want = oracle.solve(z, floor);
      const double tol = std::max(1e-9, manreg::kProjectionRelativeTolerance) * want.cost +
                         manreg::kProjectionAbsoluteTolerance * (1.0 + z.dot(P * z));
      const double excess = (got.cost - want.cost) / tol;
      const bool finite =
          std::isfinite(got.tau) && std::isfinite(got.cost) && std::isfinite(got.gradient);
      const bool consistent =
          finite && std::abs(got.cost - proj.cost(z, got.tau)) <= 1e-12 * (1.0 + got.cost);
      const bool capped = got.status == ProjectionStatus::not_converged;
      if (!capped && (!finite || !consistent || excess > 1.0) && all.failures < 20) {
        char buf[700];
        std::snprintf(
            buf, sizeof buf,
            "FAIL %s traj %d table %d mode %d floor %.17g start %.17g z %.17g %.17g %.17g %.17g "
            "%.17g %.17g %.17g got %.17g cost %.17g (%s) oracle %.17g cost %.17g",
            fam.name.c_str(), trajectory, proj.table_size(), mode, floor, start, z(0), z(1), z(2),
            z(3), z(4), z(5), z(6), got.tau, got.cost, manreg::to_string(got.status), want.tau,
            want.cost);
        MESSAGE(buf);
        std::fprintf(stderr, "%s\n", buf);  // at once: a long run that is stopped keeps it
        std::fflush(stderr);
        if (std::getenv("MANREG_RANDOM_DEBUG")) {
          for (int j = 0; j <= 20; ++j) {
            const double tj = floor + (want.tau - floor) * j / 20.0;
            std::printf("  tau %.9f cost %.12g oracle %.12g\n", tj, proj.cost(z, tj),
                        oracle.cost(z, tj));
          }
          std::printf("  T %.17g cost(T^-) %.12g yaw(T) %.9g yaw(T^-) %.9g\n", T,
                      oracle.cost(z, std::nextafter(want.tau, 0.0)), t.state(want.tau)(6),
                      t.state(std::nextafter(want.tau, 0.0))(6));
          for (int j = -10; j <= 10; ++j) {
            const double tj = want.tau + 1e-4 * j;
            std::printf("  near the oracle's: tau %.9f cost %.15g\n", tj, oracle.cost(z, tj));
          }
          double knot = 0.0;
          for (double piece : t.piece_durations()) {
            knot += piece;
            std::printf("  knot %.17g\n", knot);
          }
          // The pieces, for a reduced case (piecewise_polynomial's layout).
          for (std::size_t i = 0; i < t.piece_durations().size() && i < 40; ++i) {
            std::printf("  piece %zu duration %.17g coefficients", i, t.piece_durations()[i]);
            for (int j = 0; j < Trajectory::kChannels * Trajectory::kCoefficients; ++j)
              std::printf(
                  " %.17g",
                  t.piece_coefficients()[i * Trajectory::kChannels * Trajectory::kCoefficients +
                                         static_cast<std::size_t>(j)]);
            std::printf("\n");
          }
          const ProjectionResult again = proj.project_after(z, floor);
          std::printf("  again %.9f %.12g evals %d; global %.9f\n", again.tau, again.cost,
                      again.evaluations, proj.project_global(z).tau);
        }
      }
      for (Tally* tl : {&all, &fam_tally}) {
        ++tl->queries;
        tl->oracle_cells += want.refined_cells;
        if (capped) ++tl->capped;
        if (!capped && (!finite || !consistent || excess > 1.0)) ++tl->failures;
        if (!capped && excess > tl->worst_excess) {
          tl->worst_excess = excess;
          char buf[400];
          std::snprintf(buf, sizeof buf,
                        "%s traj %d mode %d floor %.9g: got tau %.9g cost %.12g (%s), oracle tau "
                        "%.9g cost %.12g",
                        fam.name.c_str(), trajectory, mode, floor, got.tau, got.cost,
                        manreg::to_string(got.status), want.tau, want.cost);
          tl->worst = buf;
        }
      }
    }
  }
  for (std::size_t f = 0; f < by_family.size(); ++f)
    MESSAGE(std::string(names[f]) << ": " << by_family[f].queries << " queries, "
                                  << by_family[f].failures << " failures, " << by_family[f].capped
                                  << " capped, worst excess " << by_family[f].worst_excess
                                  << " tolerances; " << by_family[f].worst);
  MESSAGE("all: " << all.queries << " queries, " << all.failures << " failures, " << all.capped
                  << " capped, worst excess " << all.worst_excess
                  << " tolerances; oracle cells refined "
                  << static_cast<double>(all.oracle_cells) /
                         static_cast<double>(std::max(1L, all.queries))
                  << " per query");
  CHECK(all.failures == 0);
  CHECK(all.capped * 100 <= all.queries);  // said so by not_converged; rare
}
