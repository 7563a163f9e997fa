// The global search is correct to its stated tolerance (projection.hpp), checked against the
// certified oracle of projection_oracle.hpp: one regression test per cause of issue 9, the
// reported cost and gradient against an evaluation at the returned tau, tiny tables, the
// evaluation cap, and a randomized run over hard families whose size is MANREG_RANDOM_CASES.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <string>
#include <vector>

#include "manreg/gains.hpp"
#include "manreg/projection.hpp"
#include "manreg/trajectory.hpp"
#include "projection_families.hpp"
#include "projection_oracle.hpp"
#include "test_support.hpp"

using manreg::Gains;
using manreg::kPi;
using manreg::Mat7;
using manreg::ProjectionResult;
using manreg::ProjectionStatus;
using manreg::Projector;
using manreg::ProjectorOptions;
using manreg::Trajectory;
using manreg::Vec3;
using manreg::Vec7;
using manreg_test::CertifiedMin;
using manreg_test::CertifiedOracle;
using manreg_test::uniform;
using manreg_test::uniform3;

namespace {

Mat7 default_metric() { return manreg::lyapunov_metric(Gains{}).P_z; }

// The stated tolerance of projection.hpp for the default options.
double tolerance(const Mat7& P, const Vec7& z, double c_min, double hysteresis = 1e-9) {
  return std::max(hysteresis, manreg::kProjectionRelativeTolerance) * c_min +
         manreg::kProjectionAbsoluteTolerance * (1.0 + z.dot(P * z));
}

bool success(ProjectionStatus s) {
  return s != ProjectionStatus::invalid_input && s != ProjectionStatus::not_converged;
}

// The reported cost and gradient are an evaluation at the reported tau: the cost against
// Projector::cost there, the gradient against a central difference of the oracle's cost.
void check_reported(const Projector& proj, const CertifiedOracle& oracle, const Vec7& z,
                    const ProjectionResult& r) {
  CAPTURE(r.tau);
  CAPTURE(r.cost);
  CAPTURE(r.gradient);
  REQUIRE(std::isfinite(r.tau));
  REQUIRE(std::isfinite(r.cost));
  REQUIRE(std::isfinite(r.gradient));
  CHECK(std::abs(r.cost - proj.cost(z, r.tau)) <= 1e-12 * (1.0 + r.cost));
  const double T = proj.trajectory().duration();
  const double d = 1e-6;
  // At a knot the answer may be a one-sided limit: its gradient is a KKT multiplier there.
  bool near_knot = false;
  double knot = 0.0;
  for (double piece : proj.trajectory().piece_durations()) {
    knot += piece;
    near_knot = near_knot || std::abs(r.tau - knot) < 2 * d;
  }
  if (!near_knot && (proj.trajectory().periodic() || (r.tau > 2 * d && r.tau < T - 2 * d))) {
    const double fd = (oracle.cost(z, r.tau + d) - oracle.cost(z, r.tau - d)) / (4.0 * d);
    // Central differences: O(d^2) from the third derivative, and no kink or knot nearby
    // (where either side would disagree, the check is skipped).
    const double left = (oracle.cost(z, r.tau) - oracle.cost(z, r.tau - d)) / (2.0 * d);
    const double right = (oracle.cost(z, r.tau + d) - oracle.cost(z, r.tau)) / (2.0 * d);
    if (std::abs(left - right) < 1e-3 * (1.0 + std::abs(fd)))
      CHECK(std::abs(fd - r.gradient) <= 1e-5 * (1.0 + std::abs(r.gradient) + r.cost));
  }
}

void check_global(const Projector& proj, const CertifiedOracle& oracle, const Vec7& z,
                  const ProjectionResult& got, double floor = 0.0) {
  const CertifiedMin want = oracle.solve(z, floor);
  CAPTURE(want.tau);
  CAPTURE(want.cost);
  CAPTURE(got.tau);
  CAPTURE(got.cost);
  const std::string status = manreg::to_string(got.status);
  CAPTURE(status);
  CHECK(success(got.status));
  CHECK(got.cost <= want.cost + tolerance(proj.metric(), z, want.cost));
  check_reported(proj, oracle, z, got);
}

}  // namespace

TEST_SUITE("projection certified") {
  TEST_CASE("cause 1: a lap of a circle rising 1 mm per lap is not mistaken for another") {
    const Trajectory t = manreg_test::helix(5, 0.5, 1.0, 0.001);
    const Mat7 P = default_metric();
    const Projector proj(t, P);
    const CertifiedOracle oracle(t, P, 20000);
    Vec7 z;
    z << 0.5, -0.0027, -1.001, 0.0054, 1.0, -0.0003, 0.0;
    const ProjectionResult got = proj.project_global(z);
    const CertifiedMin want = oracle.solve(z);
    CHECK(want.tau == doctest::Approx(3.1389).epsilon(1e-3));
    CHECK(std::abs(got.tau - want.tau) < 1e-3);
    check_global(proj, oracle, z, got);
    // Warm from a lap away must not stay there.
    const ProjectionResult warm = proj.project_warm(z, want.tau + kPi);
    CHECK(warm.cost <= want.cost + tolerance(P, z, want.cost));
  }

  TEST_CASE("cause 2: two minima either side of the yaw-wrap kink") {
    // 20 s long: the auto table puts both minima in one interval.
    const Trajectory t = manreg_test::yaw_ramp(20.0, 1.0, 0.0, 0.02);
    const Mat7 P = default_metric();
    const Projector proj(t, P);
    const CertifiedOracle oracle(t, P, 20000);
    Vec7 z;
    z << 1.0, 0.0, -1.0, 1.0, 0.0, 0.0, 3.161593;
    const ProjectionResult got = proj.project_global(z);
    const CertifiedMin want = oracle.solve(z);
    CHECK(want.tau == doctest::Approx(0.995722).epsilon(1e-5));
    check_global(proj, oracle, z, got);
    // Warm answers near a yaw error of +-pi: never a wrong one accepted.
    int checked = 0;
    for (int k = 0; k < 400; ++k) {
      Vec7 zk = z;
      zk(0) = uniform(0.2, 19.8);
      zk(6) = 0.02 * zk(0) + kPi + uniform(-0.01, 0.01);
      const CertifiedMin w = oracle.solve(zk);
      for (double start : {zk(0) - 0.02, zk(0), zk(0) + 0.02, uniform(0.0, 20.0)}) {
        const ProjectionResult r = proj.project_warm(zk, start);
        CAPTURE(k);
        CAPTURE(start);
        CAPTURE(r.tau);
        CAPTURE(w.tau);
        CHECK(r.cost <= w.cost + tolerance(P, zk, w.cost));
        ++checked;
      }
    }
    CHECK(checked == 1600);
  }

  TEST_CASE("cause 3: a minimum at a one-sided limit of a knot that jumps") {
    const Mat7 P = default_metric();
    // A line x = tau on [0, 1], then from x = 1 + 2e-5 on: the state jumps forward at the
    // knot. Just past x = 1 the nearest point is the left limit, and a second part of the
    // curve (the way back, 4 mm aside) is almost as close everywhere around it.
    std::vector<double> c(
        static_cast<std::size_t>(3 * Trajectory::kChannels * Trajectory::kCoefficients), 0.0);
    auto at = [&](int piece, int ch, int pw) -> double& {
      return c[static_cast<std::size_t>(
          (piece * Trajectory::kChannels + ch) * Trajectory::kCoefficients + pw)];
    };
    at(0, 0, 1) = 1.0;         // x = t
    at(0, 2, 0) = -1.0;        // 1 m up
    at(1, 0, 0) = 1.0 + 2e-5;  // jumps 20 um forward
    at(1, 0, 1) = 1.0;
    at(1, 2, 0) = -1.0;
    at(1, 0, 2) = -1.0 / 0.8;  // out to x = 1.2 and back over 0.8 s ...
    at(2, 0, 0) = 1.0 + 2e-5;
    at(2, 0, 1) = -1.0;  // ... and returns along x, 4 mm aside in y
    at(2, 1, 0) = 0.004;
    at(2, 2, 0) = -1.0;
    const Trajectory t = Trajectory::piecewise_polynomial({1.0, 0.8, 1.0}, c, false);
    const Projector proj(t, P);
    const CertifiedOracle oracle(t, P, 40000);
    for (int k = 0; k < 200; ++k) {
      Vec7 z = Vec7::Zero();
      z(0) = 1.0 + uniform(0.0, 1e-5);
      z(1) = uniform(0.0, 0.004);
      z(2) = -1.0;
      z(3) = uniform(-1.0, 1.0);
      const CertifiedMin want = oracle.solve(z);
      CAPTURE(k);
      check_global(proj, oracle, z, proj.project_global(z));
      const ProjectionResult warm = proj.project_warm(z, uniform(0.0, 2.8));
      CHECK(warm.cost <= want.cost + tolerance(P, z, want.cost));
    }
    // Bundled files whose knots jump by their rounding: states 10 um from the curve within
    // 1 ms of a knot, where a one-sided limit at the knot is not the minimum (the projector
    // before the knot bounds answered the limit, 2 to 330 tolerances worse).
    struct KnotQuery {
      const char* file;
      Vec7 z;
    };
    auto state = [](double x, double y, double zz, double vx, double vy, double vz) {
      Vec7 out;
      out << x, y, zz, vx, vy, vz, 0.0;
      return out;
    };
    const KnotQuery fixed[] = {
        {"crazyswarm__scripts__sequence_trajectories__1__12.csv",
         state(-0.25594569496335962, 0.080006764186034848, -1.7806673340447736,
               0.0025791431713964464, -0.024168978988898839, 0.038619186989857987)},
        {"crazyswarm__scripts__sequence_trajectories__1__7.csv",
         state(-0.14035997164419664, 0.022393431274688212, -1.8054331396463121,
               0.019798242676267855, 0.01040533341199968, -0.016569997638489958)},
        {"crazyswarm__scripts__sequence_trajectories__4__15.csv",
         state(-0.2901783659537559, -0.24322333306795033, -1.8403855139753362, 0.020678999202162193,
               0.09946700018504484, -0.022315999108318333)},
        {"crazyswarm__scripts__sequence_trajectories__5__15.csv",
         state(0.2645062363401578, -0.38949992717347204, -1.5933099318516057, -0.069835378715036256,
               0.09964504354283045, -0.0062669642638668111)},
        {"crazyswarm__scripts__sequence_trajectories__6__14.csv",
         state(0.31574719353618069, 0.058026504642609507, -1.2509728804232523,
               -0.048637564615523626, -0.015124178882209464, 0.021314238542792432)},
        {"crazyswarm__scripts__sequence_trajectories__6__9.csv",
         state(0.39783380818884817, 0.33584765126560567, -1.3580040485500442, 0.021885628582477824,
               0.016884941363324978, -0.0087164538263572559)},
        {"crazyswarm__scripts__sequence_trajectories__7__15.csv",
         state(-0.76959270886956122, 0.07660046322744915, -1.4400168850814745,
               -0.017620769295658235, 0.03231858235891906, -0.022974703923677592)},
    };
    for (const KnotQuery& kq : fixed) {
      const Trajectory f = Trajectory::from_crazyswarm_csv(manreg_test::data_dir() + "/" + kq.file);
      const Projector pf(f, P);
      const CertifiedOracle of(f, P, 8000);
      const std::string name = kq.file;
      CAPTURE(name);
      check_global(pf, of, kq.z, pf.project_global(kq.z));
      const CertifiedMin want = of.solve(kq.z);
      for (double start : {0.0, want.tau - 0.02, want.tau + 0.02, f.duration()}) {
        const ProjectionResult warm = pf.project_warm(kq.z, start);
        CAPTURE(start);
        CHECK(warm.cost <= want.cost + tolerance(P, kq.z, want.cost));
      }
    }
    manreg_test::rng().seed(3);
    for (const std::string name : {"crazyswarm__scripts__sequence_trajectories__1__1.csv",
                                   "crazyswarm__scripts__sequence_trajectories__2__7.csv",
                                   "crazyswarm__scripts__sequence_trajectories__1__12.csv",
                                   "crazyswarm__scripts__sequence_trajectories__6__14.csv"}) {
      const Trajectory f = Trajectory::from_crazyswarm_csv(manreg_test::data_dir() + "/" + name);
      const Projector pf(f, P);
      const CertifiedOracle of(f, P, 8000);
      double knot = 0.0;
      for (double d : f.piece_durations()) {
        knot += d;
        if (knot >= f.duration()) break;
        for (int k = 0; k < 6; ++k) {
          const bool close = k % 2 == 1;
          Vec7 z = f.state(knot + (close ? uniform(-1e-3, 1e-3) : uniform(-0.01, 0.01)));
          z.head<3>() += close ? uniform3(-1e-5, 1e-5) : uniform3(-1e-4, 1e-4);
          CAPTURE(name);
          CAPTURE(knot);
          check_global(pf, of, z, pf.project_global(z));
        }
      }
    }
  }

  TEST_CASE("a warm answer beside a knot whose jump leaves a lower minimum on the other piece") {
    // x = t on both pieces, the second starting J back and delta aside: z between the two
    // minima (one per piece), nearer the piece the warm start is not on. The one-sided limits
    // at the knot both cost more than the answer there, so only their slopes show the other.
    const Mat7 P = default_metric();
    const int C = Trajectory::kCoefficients;
    int checked = 0;
    for (double J : {1e-4, 3e-4, 1e-3})
      for (double delta : {1e-6, 1e-5})
        for (double d : {1e-4, 1e-3})
          for (int near_side = 0; near_side < 2; ++near_side) {
            std::vector<double> c(static_cast<std::size_t>(2 * Trajectory::kChannels * C), 0.0);
            auto at = [&](int piece, int ch, int pw) -> double& {
              return c[static_cast<std::size_t>((piece * Trajectory::kChannels + ch) * C + pw)];
            };
            at(0, 0, 1) = at(1, 0, 1) = 1.0;
            at(0, 2, 0) = at(1, 2, 0) = -1.0;
            at(1, 0, 0) = 1.0 - J;
            at(1 - near_side, 1, 0) = delta;  // the far piece is delta aside
            const Trajectory t = Trajectory::piecewise_polynomial({1.0, 1.0}, c, false);
            const Projector proj(t, P);
            const CertifiedOracle oracle(t, P, 20000);
            Vec7 z;
            z << 1.0 - 0.5 * J, -d, -1.0, 1.0, 0.0, 0.0, 0.0;
            const CertifiedMin want = oracle.solve(z);
            // On the near piece: 1 - J/2 (left) or 1 + J/2 (right); the warm start on the other.
            CHECK(std::abs(want.tau - (near_side == 0 ? 1.0 - 0.5 * J : 1.0 + 0.5 * J)) < 1e-6);
            const double start = near_side == 0 ? 1.0 + 0.5 * J + 0.01 : 1.0 - 0.5 * J - 0.01;
            const ProjectionResult warm = proj.project_warm(z, start);
            CAPTURE(J);
            CAPTURE(delta);
            CAPTURE(d);
            CAPTURE(near_side);
            CAPTURE(warm.tau);
            CAPTURE(want.tau);
            CHECK(warm.cost <= want.cost + tolerance(P, z, want.cost));
            ++checked;
          }
    CHECK(checked == 24);
  }

  TEST_CASE("cause 4: a take-off sliding into a hover: the strict minimum before the plateau") {
    const Mat7 P = default_metric();
    manreg_test::rng().seed(4);
    // A 2 s rise into a 3 s hover, and a 1 s rise into a 300 s hover: its table spacing
    // (0.15 s) puts the strict minimum a fraction of a spacing before the plateau, whose
    // rounding-size noise makes every candidate of the scan a plateau sample (the projector
    // before the branch-and-bound answered the plateau's end or a plateau point, clamped_end
    // or degenerate, on 60 % of these queries).
    const double rises[2] = {2.0, 1.0}, hovers[2] = {3.0, 300.0};
    for (int c = 0; c < 2; ++c) {
      const double rise = rises[c], hover = hovers[c];
      const Trajectory t = manreg_test::take_off(1.0, rise, hover);
      const Projector proj(t, P);
      const CertifiedOracle oracle(t, P, 40000);
      int strict = 0, capped = 0;
      for (int k = 0; k < 200; ++k) {
        // Near the hover point, still climbing: the reference just before the plateau matches
        // the velocity better than the plateau does.
        Vec7 z = t.state(rise);
        z(2) += uniform(-0.02, 0.002);
        z(5) = c == 0 ? -uniform(0.001, 0.05) : -uniform(0.0, 0.01);
        z.head<2>() += Eigen::Vector2d(uniform(-0.01, 0.01), uniform(-0.01, 0.01));
        const CertifiedMin want = oracle.solve(z);
        const ProjectionResult got = proj.project_global(z);
        CAPTURE(hover);
        CAPTURE(k);
        if (got.status ==
            ProjectionStatus::not_converged) {  // the cap on the long plateau: said so
          ++capped;
          CHECK(got.cost <= want.cost * 1.01);
          continue;
        }
        check_global(proj, oracle, z, got);
        if (want.tau < rise && oracle.cost(z, rise) > want.cost * (1.0 + 1e-6) + 1e-12) {
          ++strict;
          CHECK(got.status != ProjectionStatus::degenerate);
          CHECK(got.tau < rise);
        }
      }
      CAPTURE(hover);
      CHECK(strict > 50);
      CHECK(capped <= 10);
    }
  }

  TEST_CASE("tiny tables never miss a basin with a success status") {
    const Mat7 P = default_metric();
    std::vector<Trajectory> ts;
    ts.push_back(Trajectory::from_crazyswarm_csv(
        manreg_test::data_dir() +
        "/crazyswarm2__crazyflie_examples__crazyflie_examples__data__figure8.csv"));
    ts.push_back(Trajectory::lemniscate(Vec3::Zero(), 1.5, 1.0, 8.0));
    ts.push_back(manreg_test::yaw_ramp(4.0, 0.5, 0.0, kPi));
    ts.push_back(manreg_test::helix(3, 0.5, 1.0, 0.01));
    // Files whose few-sample tables the projector before the branch-and-bound answered wrong
    // with a success status (2 to 13 of 40 queries per size).
    ts.push_back(Trajectory::from_crazyswarm_csv(
        manreg_test::data_dir() + "/crazyswarm2__systemtests__figure8_ideal_traj.csv"));
    ts.push_back(Trajectory::from_crazyswarm_csv(
        manreg_test::data_dir() + "/crazyswarm2__crazyflie_examples__crazyflie_examples__data__"
                                  "multi_trajectory__traj0.csv",
        Vec3::Zero(), INFINITY));
    ts.push_back(manreg_test::take_off(1.0, 2.0, 3.0));
    manreg_test::rng().seed(8);
    int queries = 0, checked = 0;
    for (const Trajectory& t : ts) {
      const CertifiedOracle oracle(t, P, 20000);
      for (int size : {8, 12, 16, 32}) {
        ProjectorOptions o;
        o.table_size = size;
        const Projector proj(t, P, o);
        for (int k = 0; k < 40; ++k) {
          Vec7 z = t.state(uniform(0.0, t.duration()));
          const double scale = k % 2 == 0 ? 0.3 : 0.05;
          z.head<3>() += uniform3(-scale, scale);
          z.segment<3>(3) += uniform3(-scale, scale);
          z(6) += uniform(-kPi, kPi);
          const ProjectionResult got = proj.project_global(z);
          CAPTURE(size);
          CAPTURE(k);
          ++queries;
          if (got.status == ProjectionStatus::not_converged) continue;  // cap hit: said so
          ++checked;
          check_global(proj, oracle, z, got);
        }
      }
    }
    CHECK(checked * 10 >= queries * 9);  // the cap is rare even here
  }

  TEST_CASE("a smooth minimum's tau is its critical point, not a point cheaper by rounding") {
    // A yaw-coupled metric (P = A A^T + 0.2 I) on the figure8 with 128 samples: the
    // branch-and-bound's bisection midpoints beside the polished minimum, cheaper by rounding
    // alone, were taken (tau 7e-9 s off, the gradient 5e-8). Checked by central differences.
    const double a[49] = {
        0.66647708400454242,   0.85075310238206447,    0.74654268554716485,   0.66207508168279894,
        0.95886825861356595,   0.48762241447699362,    0.80673268055856817,   0.96719147635958702,
        0.33376066914469038,   -0.0054829618919095546, -0.67206399313735954,  0.66002366769128651,
        0.77789750032960314,   -0.84601063832920542,   0.29941397220800359,   -0.50391176319863262,
        0.25895940664175865,   -0.541726040440484,     0.40123992944193998,   -0.36626572504931398,
        -0.34244591339605202,  -0.5371440954213702,    -0.85167806029863569,  0.26614438708226396,
        -0.55268717350097707,  0.30226416480832929,    0.021371942489115447,  0.94293141921187362,
        -0.43991597343232292,  0.092213755982096135,   0.43853715222260781,   -0.77343889035910318,
        -0.057033141635839391, 0.18507983776977288,    0.88863619225501833,   -0.098164883953595905,
        -0.32729774868455608,  0.69536887188226393,    -0.13097340852533157,  -0.99353708047118838,
        -0.31011409000964563,  0.19696259926863147,    0.66648658815142081,   -0.53221659061136495,
        0.35095196093942604,   -0.034099440571898287,  -0.036128353809997571, -0.39008863335013788,
        0.42417451991894017};
    const Mat7 A = Eigen::Map<const Mat7>(a);
    const Mat7 P = A * A.transpose() + 0.2 * Mat7::Identity();
    const Trajectory t = Trajectory::from_crazyswarm_csv(
        manreg_test::data_dir() +
        "/crazyswarm2__crazyflie_examples__crazyflie_examples__data__figure8.csv");
    ProjectorOptions o;
    o.table_size = 128;
    const Projector proj(t, P, o);
    Vec7 zs[2];
    zs[0] << -0.88193085127117543, -0.34964622321443856, -0.0080318388082892111,
        0.55272016119360134, -0.77355043974183146, -0.0025479156117287826, 1.7120286762296315;
    zs[1] << -0.14310484654738032, 0.0095539931969897962, 0.03489202597373442, 0.20151679345123255,
        0.39822926580679341, 0.11840333881264509, 0.63019713942868671;
    for (const Vec7& z : zs) {
      const ProjectionResult got = proj.project_global(z);
      const double d = 1e-5, h = 1e-4;
      const double slope =
          (proj.cost(z, got.tau + d) - proj.cost(z, got.tau - d)) / (4.0 * d);  // g
      const double H =
          (proj.cost(z, got.tau + h) + proj.cost(z, got.tau - h) - 2.0 * got.cost) / (2.0 * h * h);
      CAPTURE(got.tau);
      CAPTURE(got.gradient);
      CAPTURE(slope);
      CAPTURE(H);
      REQUIRE(H > 1.0);
      CHECK(got.status == ProjectionStatus::converged);
      CHECK(std::abs(slope) <= 1e-9 * H + 1e-10);  // tau within about 1e-9 s of g = 0
      CHECK(std::abs(got.gradient) <= 1e-9 * H);
    }
  }

  TEST_CASE("a query at the centre of a multi-lap helix costs a bounded number of evaluations") {
    const Mat7 P = default_metric();
    const Trajectory t = manreg_test::helix(5, 0.5, 1.0, 0.001);
    const Projector proj(t, P);
    const CertifiedOracle oracle(t, P, 20000);
    for (double dz : {0.0, -0.0025, -0.004}) {
      Vec7 z = Vec7::Zero();
      z(2) = -1.0 + dz;
      const ProjectionResult got = proj.project_global(z);
      CAPTURE(dz);
      CAPTURE(got.evaluations);
      CHECK(got.evaluations <= manreg::kProjectionEvaluationCap + 100);
      REQUIRE(std::isfinite(got.cost));
      if (got.status != ProjectionStatus::not_converged) check_global(proj, oracle, z, got);
    }
  }

  TEST_CASE("reported cost and gradient are an evaluation at the returned tau") {
    const Mat7 P = default_metric();
    std::vector<Trajectory> ts;
    ts.push_back(Trajectory::from_crazyswarm_csv(
        manreg_test::data_dir() +
        "/crazyswarm2__crazyflie_examples__crazyflie_examples__data__figure8.csv"));
    ts.push_back(Trajectory::from_crazyswarm_csv(
        manreg_test::data_dir() + "/crazyswarm__scripts__sequence_trajectories__1__3.csv"));
    ts.push_back(Trajectory::circle(Vec3(0, 0, -1), 1.0, 0.5));
    for (const Trajectory& t : ts) {
      const Projector proj(t, P);
      const CertifiedOracle oracle(t, P, 4000);
      double tau = 0.0;
      for (int k = 0; k < 300; ++k) {
        const double s = std::min(t.duration(), 0.01 * k);
        Vec7 z = t.state(s);
        z.head<3>() += uniform3(-0.02, 0.02);
        const ProjectionResult w = k == 0 ? proj.project_global(z) : proj.project_warm(z, tau);
        tau = w.tau;
        CAPTURE(k);
        check_reported(proj, oracle, z, w);
        check_reported(proj, oracle, z, proj.project_global(z));
        if (!t.periodic()) check_reported(proj, oracle, z, proj.project_after(z, 0.5 * s));
      }
    }
  }

  TEST_CASE("a cost that overflows is never a success") {
    const Mat7 P = default_metric();
    const Trajectory t = Trajectory::circle(Vec3(0, 0, -1), 1.0, 0.5);
    const Projector proj(t, P);
    for (double big : {1e154, 1e160, 1e200, 1e300}) {
      Vec7 z = Vec7::Zero();
      z(0) = big;
      for (const ProjectionResult& r :
           {proj.project_global(z), proj.project_global(z, 1.0), proj.project_warm(z, 1.0)}) {
        CAPTURE(big);
        const std::string status = manreg::to_string(r.status);
        CAPTURE(status);
        if (!std::isfinite(r.cost) || !std::isfinite(r.tau) || !std::isfinite(r.gradient))
          CHECK(r.status == ProjectionStatus::invalid_input);
        CHECK(std::isfinite(r.tau));
      }
    }
    const Trajectory line = Trajectory::line(Vec3(0, 0, -1), Vec3(2, 0, -1), 1.0);
    const Projector pl(line, P);
    Vec7 z = Vec7::Zero();
    z(1) = 1e155;
    for (const ProjectionResult& r :
         {pl.project_global(z), pl.project_after(z, 1.0), pl.project_warm(z, 0.5)}) {
      if (!std::isfinite(r.cost) || !std::isfinite(r.gradient))
        CHECK(r.status == ProjectionStatus::invalid_input);
      CHECK(std::isfinite(r.tau));
    }
  }

  TEST_CASE("a warm start at a rest start, where the cost is flat, searches its bracket") {
    // At a take-off's first instant z_d' = 0: g = 0 there whatever z is, and Newton from
    // tau_prev = 0 stops at once (clamped_start). The minimum a few milliseconds in is found
    // from the bracket's best table sample instead of by the global search.
    const Mat7 P = default_metric();
    manreg_test::rng().seed(11);
    std::vector<Trajectory> curves;
    curves.push_back(Trajectory::from_crazyswarm_csv(
        manreg_test::data_dir() +
        "/crazyswarm2__crazyflie_examples__crazyflie_examples__data__figure8.csv"));
    curves.push_back(manreg_test::take_off(1.0, 2.0, 2.0, 0.0));
    for (const Trajectory& t : curves) {
      const Projector proj(t, P);
      const CertifiedOracle oracle(t, P, 20000);
      int warm = 0, interior = 0;
      for (int k = 0; k < 100; ++k) {
        Vec7 z = t.state(uniform(0.005, 0.04));
        z.head<3>() += uniform3(-1e-4, 1e-4);
        z.segment<3>(3) += uniform3(-1e-3, 1e-3);
        const ProjectionResult got = proj.project_warm(z, 0.0);
        const CertifiedMin want = oracle.solve(z);
        CAPTURE(k);
        CAPTURE(got.tau);
        CAPTURE(want.tau);
        CHECK(success(got.status));
        CHECK(got.cost <= want.cost + tolerance(P, z, want.cost));
        check_reported(proj, oracle, z, got);
        if (got.status != ProjectionStatus::fell_back_to_global) ++warm;
        if (got.status == ProjectionStatus::converged && got.tau > 0.0) ++interior;
      }
      MESSAGE(warm << " of 100 answered warm, " << interior << " inside");
      // Before the search from the best sample: 34 and 41 warm, none inside.
      CHECK(warm >= 50);
      CHECK(interior >= 10);
    }
  }
}  // TEST_SUITE
