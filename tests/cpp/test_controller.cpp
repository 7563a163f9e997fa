// The controller: tracking and maneuver regulation share gains and differ only in tau.
#include <doctest/doctest.h>

#include <algorithm>
#include <limits>
#include <memory>
#include <random>
#include <vector>

#include "manreg/controller.hpp"
#include "manreg/model.hpp"
#include "test_support.hpp"

using namespace manreg;
using manreg_test::rk4;

namespace {

ControllerConfig config_for(TimeSource source, const Gains& gains) {
  ControllerConfig c;
  c.gains = gains;
  c.time_source = source;
  return c;
}

Trajectory paper_circle() { return Trajectory::circle(Vec3(0, 0, -1), 0.25, 0.1); }

}  // namespace

TEST_CASE("on the reference, tracking and maneuver regulation give identical commands") {
  for (const Gains& gains : {Gains::crazyflie(), Gains::crazyflie_pd()}) {
    for (const Trajectory& traj :
         {paper_circle(), Trajectory::lemniscate(Vec3(0, 0, -1), 1.0, 0.6, 8.0, 0.4)}) {
      Controller tracking(traj, config_for(TimeSource::clock, gains));
      Controller regulation(traj, config_for(TimeSource::projection, gains));
      ControlOutput a, b;
      for (double t = 0.0; t < 1.5 * traj.duration(); t += 0.01) {
        const Vec7 z = traj.state(t);
        tracking.step(t, z, a);
        regulation.step(t, z, b);
        REQUIRE(a.tau == doctest::Approx(t).epsilon(1e-12));
        REQUIRE(b.tau == doctest::Approx(t).epsilon(1e-9));
        CHECK((a.command.as_vector() - b.command.as_vector()).norm() <= 1e-7);
        CHECK(a.lyapunov <= 1e-20);
        CHECK(b.lyapunov <= 1e-16);
      }
    }
  }
}

TEST_CASE("maneuver regulation converges from an offset with V non-increasing") {
  const Gains gains = Gains::crazyflie_pd();
  const Trajectory traj = paper_circle();
  Controller regulation(traj, config_for(TimeSource::projection, gains));
  const VehicleParams vehicle;
  Vec7 x = traj.state(0.0);
  x.segment<3>(0) += Vec3(0.04, -0.03, 0.02);
  x.segment<3>(3) += Vec3(-0.05, 0.02, 0.03);
  x[6] += 0.2;
  const double dt = 1e-3;
  ControlOutput out;
  double v_prev = std::numeric_limits<double>::infinity(), v0 = 0.0;
  int increases = 0;
  for (int k = 0; k < 8000; ++k) {
    regulation.step(k * dt, x, out);
    REQUIRE(out.status == Status::ok);
    if (k == 0) v0 = out.lyapunov;
    if (out.lyapunov > v_prev * (1.0 + 1e-9) + 1e-15) ++increases;
    v_prev = out.lyapunov;
    x = rk4(vehicle, x, out.command.as_vector(), dt);
  }
  CHECK(increases == 0);
  CHECK(v_prev < 1e-8 * v0);
}

TEST_CASE("held still, maneuver regulation keeps its reference, tracking's runs away") {
  const Trajectory traj = paper_circle();
  ControllerConfig clock = config_for(TimeSource::clock, Gains::crazyflie());
  ControllerConfig projection = config_for(TimeSource::projection, Gains::crazyflie());
  clock.disturbance_rejection = projection.disturbance_rejection = DisturbanceRejection::paper;
  Controller tracking(traj, clock);
  Controller regulation(traj, projection);
  Vec7 held = traj.state(0.0);
  held.segment<3>(3).setZero();  // held in the hand at p_d(0), not moving
  ControlOutput a, b;
  for (double t = 0.0; t <= 5.0; t += 0.01) {
    tracking.step(t, held, a);
    regulation.step(t, held, b);
  }
  CHECK(a.tau == doctest::Approx(5.0).epsilon(1e-9));
  CHECK(std::abs(std::remainder(b.tau, traj.duration())) < 0.05);  // periodic: modulo T
  CHECK((a.z_ref.head<3>() - held.head<3>()).norm() > 0.3);
  CHECK((b.z_ref.head<3>() - held.head<3>()).norm() < 0.01);
}

TEST_CASE("the control step allocates nothing and survives bad input") {
  const Trajectory traj = Trajectory::lemniscate(Vec3(0, 0, -1), 1.0, 0.5, 6.0);
  for (TimeSource source : {TimeSource::clock, TimeSource::projection}) {
    Controller c(traj, config_for(source, Gains::crazyflie()));
    ControlOutput out;
    Vec7 z = traj.state(0.0);
    c.step(0.0, z, out);  // first step may do the global search
    const long before = manreg_test::allocation_count();
    for (int k = 1; k < 5000; ++k) {
      const double t = 0.01 * k;
      z = traj.state(t);
      z.head<3>() += Vec3(0.01 * std::sin(t), 0.02, -0.01);
      c.step(t, z, out);
    }
    CHECK(manreg_test::allocation_count() == before);

    const double nan = std::numeric_limits<double>::quiet_NaN();
    z[2] = nan;
    CHECK(has(c.step(60.0, z, out), Status::invalid_input));
    CHECK(out.command.as_vector().allFinite());
    CHECK(out.command.thrust == doctest::Approx(VehicleParams{}.hover_thrust()));
    CHECK(std::isfinite(out.tau));
    CHECK(out.z_ref.allFinite());
    CHECK(has(c.step(nan, traj.state(0.0), out), Status::invalid_input));
    CHECK(out.command.as_vector().allFinite());
  }
}

TEST_CASE("a finite maneuver ends at rest at its end point") {
  const Trajectory line = Trajectory::line(Vec3(0, 0, -1), Vec3(1, 0, -1), 0.5);
  Controller regulation(line, config_for(TimeSource::projection, Gains::crazyflie_pd()));
  ControlOutput out;
  Vec7 z = Vec7::Zero();
  z << 1.3, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0;  // beyond the end
  regulation.step(0.0, z, out);
  CHECK(has(out.status, Status::projection_clamped));
  CHECK(out.tau == doctest::Approx(line.duration()));
  CHECK((out.z_ref.head<3>() - Vec3(1, 0, -1)).norm() < 1e-12);
  CHECK(out.z_ref.segment<3>(3).norm() == 0.0);
}

TEST_CASE("bad configuration is rejected at construction with the value named") {
  ControllerConfig c;
  c.gains.kd[0] = -2.0;
  CHECK_THROWS_WITH_AS(Controller(paper_circle(), c), doctest::Contains("kd[0]"),
                       std::invalid_argument);
  c = ControllerConfig{};
  c.vehicle.mass = 0.0;
  CHECK_THROWS_WITH_AS(Controller(paper_circle(), c), doctest::Contains("mass"),
                       std::invalid_argument);
  c = ControllerConfig{};
  c.integral_limit[2] = -1.0;
  CHECK_THROWS_WITH_AS(Controller(paper_circle(), c), doctest::Contains("integral_limit[2]"),
                       std::invalid_argument);
}

TEST_CASE("a rest-to-rest maneuver starts and finishes under maneuver regulation") {
  const Trajectory figure8 = Trajectory::from_crazyswarm_csv(
      manreg_test::data_dir() +
          "/crazyswarm2__crazyflie_examples__crazyflie_examples__data__figure8.csv",
      Vec3(0, 0, -1));
  const VehicleParams vehicle;
  const double dt = 2e-4;
  std::vector<Vec4> commands[2];
  int source_index = 0;
  for (TimeSource source : {TimeSource::clock, TimeSource::projection}) {
    Controller c(figure8, config_for(source, Gains::crazyflie()));
    Vec7 x = figure8.state(0.0);  // at rest, exactly on the reference
    ControlOutput out;
    double worst = 0.0;
    for (int k = 0; k * dt < figure8.duration() + 1.0; ++k) {
      c.step(k * dt, x, out);
      commands[source_index].push_back(out.command.as_vector());
      worst = std::max(worst, (x.head<3>() - out.z_ref.head<3>()).norm());
      x = rk4(vehicle, x, out.command.as_vector(), dt);
    }
    CHECK(out.tau >= figure8.duration());
    INFO("worst " << worst);
    CHECK(worst < 1e-4);  // the zero-order hold's error, O(dt)
    CHECK((x.head<3>() - figure8.state(figure8.duration()).head<3>()).norm() < 1e-5);
    ++source_index;
  }
  double difference = 0.0;
  for (std::size_t k = 0; k < commands[0].size(); ++k)
    difference = std::max(difference, (commands[0][k] - commands[1][k]).norm());
  INFO("difference " << difference);
  CHECK(difference < 1e-3);
}

TEST_CASE("the commanded thrust respects max_thrust") {
  ControllerConfig c = config_for(TimeSource::clock, Gains::crazyflie_pd());
  c.max_thrust = 0.31;  // the limit the paper's ground station hit
  Controller tracking(paper_circle(), c);
  ControlOutput out;
  Vec7 z = paper_circle().state(0.0);
  z[2] += 1.0;  // a metre too low: climb hard
  CHECK(has(tracking.step(0.0, z, out), Status::thrust_saturated_high));
  CHECK(out.command.thrust == doctest::Approx(0.31));
  c.max_thrust = 0.2;  // below hover
  CHECK_THROWS_WITH_AS(Controller(paper_circle(), c), doctest::Contains("max_thrust"),
                       std::invalid_argument);
}

TEST_CASE("without the rest rule, pure projection never leaves a rest start") {
  const Trajectory turn =
      Trajectory::turn(Vec3(0.5, 0, -1), kPi, 0.5 * kPi, 0.2, 0.5, 0.5, 0.15, 0.5);
  ControllerConfig c = config_for(TimeSource::projection, Gains::crazyflie());
  c.rest_speed = 0.0;
  Controller regulation(turn, c);
  const VehicleParams vehicle;
  Vec7 x = turn.state(0.0);
  ControlOutput out;
  for (int k = 0; k < 2000; ++k) {
    regulation.step(k * 1e-3, x, out);
    x = rk4(vehicle, x, out.command.as_vector(), 1e-3);
  }
  CHECK(out.tau < 0.05);  // stuck where z_d' = 0: the degenerate place the rule handles
  CHECK((x.head<3>() - Vec3(0.5, 0, -1)).norm() < 1e-3);
}

TEST_CASE("from a noisy rest start, maneuver regulation sets off on a maneuver that ends there") {
  // The figure8 ends at rest where it starts: at the start, measurement noise alone makes
  // the end as close as the start. branch_hysteresis keeps the start until the vehicle is
  // on its way; with the exact argmin the reference sits at the end and nothing moves.
  const Trajectory figure8 = Trajectory::from_crazyswarm_csv(
      manreg_test::data_dir() +
          "/crazyswarm2__crazyflie_examples__crazyflie_examples__data__figure8.csv",
      Vec3(0, 0, -1));
  const VehicleParams vehicle;
  const double T = figure8.duration();
  for (double hysteresis : {ControllerConfig{}.branch_hysteresis, 0.0}) {
    ControllerConfig config = config_for(TimeSource::projection, Gains{});
    config.branch_hysteresis = hysteresis;
    Controller regulation(figure8, config);
    std::mt19937_64 rng(7);
    std::normal_distribution<double> noise(0.0, 1.0);
    Vec7 x = figure8.state(0.0);
    ControlOutput out;
    double furthest = 0.0, worst = 0.0;
    for (int k = 0; k * 0.01 < T + 1.0; ++k) {
      Vec7 z = x;
      for (int i = 0; i < 3; ++i) {
        z[i] += 0.001 * noise(rng);
        z[3 + i] += 0.01 * noise(rng);
      }
      regulation.step(k * 0.01, z, out);
      for (int j = 0; j < 10; ++j) x = rk4(vehicle, x, out.command.as_vector(), 1e-3);
      furthest = std::max(furthest, out.tau < T - 0.5 ? out.tau : 0.0);
      worst = std::max(worst, (x.head<3>() - out.z_ref.head<3>()).norm());
    }
    CAPTURE(hysteresis);
    INFO("furthest tau short of the end " << furthest << ", worst " << worst);
    if (hysteresis > 0.0) {
      CHECK(furthest > T - 1.0);  // flew (nearly) the whole maneuver
      CHECK(worst < 0.2);
    } else {
      CHECK(furthest < 0.5);  // never set off
    }
  }
}

TEST_CASE("max_rewind: tau never falls more than it behind the furthest point reached") {
  const Trajectory figure8 = Trajectory::from_crazyswarm_csv(
      manreg_test::data_dir() +
          "/crazyswarm2__crazyflie_examples__crazyflie_examples__data__figure8.csv",
      Vec3(0, 0, -1));
  const double T = figure8.duration();
  for (double rewind : {ControllerConfig{}.max_rewind, std::numeric_limits<double>::infinity()}) {
    ControllerConfig config = config_for(TimeSource::projection, Gains{});
    config.max_rewind = rewind;
    Controller regulation(figure8, config);
    ControlOutput out;
    // On the reference up to 0.7 T, then the state of 0.3 T (a return far along the curve).
    int k = 0;
    for (; k * 0.01 <= 0.7 * T; ++k) {
      const Status s = regulation.step(k * 0.01, figure8.state(k * 0.01), out);
      CHECK(!has(s, Status::rewind_held));
    }
    const double reached = out.tau;
    const long before = manreg_test::allocation_count();
    const Status s = regulation.step(k * 0.01, figure8.state(0.3 * T), out);
    CHECK(manreg_test::allocation_count() == before);  // the search after the floor too
    CAPTURE(rewind);
    if (std::isfinite(rewind)) {
      CHECK(has(s, Status::rewind_held));
      CHECK(out.tau >= reached - rewind - 1e-12);
      // the best point after the floor: no sample there is closer
      const double floor = reached - rewind;
      const Vec7 z = figure8.state(0.3 * T);
      double best = std::numeric_limits<double>::infinity();
      for (int i = 0; i <= 20000; ++i)
        best = std::min(best, regulation.projector().cost(z, floor + (T - floor) * i / 20000.0));
      CHECK(out.projection.cost <= best * (1.0 + 1e-9) + 1e-15);
    } else {
      CHECK(!has(s, Status::rewind_held));
      CHECK(out.tau == doctest::Approx(0.3 * T).epsilon(1e-6));
    }
  }
  ControllerConfig bad;
  bad.max_rewind = -1.0;
  CHECK_THROWS_WITH_AS(bad.validate(), doctest::Contains("max_rewind = -1"), std::invalid_argument);
  bad = ControllerConfig{};
  bad.arrival_radius = -0.1;
  CHECK_THROWS_WITH_AS(bad.validate(), doctest::Contains("arrival_radius = -0.1"),
                       std::invalid_argument);
}

TEST_CASE("yaw_setpoint is the reference heading psi_d(tau), also on invalid input") {
  // a piece whose yaw turns: psi(tau) = 0.2 + 0.5 tau over 2 s
  std::vector<double> coefficients(Trajectory::kChannels * Trajectory::kCoefficients, 0.0);
  coefficients[0 * Trajectory::kCoefficients + 1] = 0.3;  // x = 0.3 tau
  coefficients[2 * Trajectory::kCoefficients] = -1.0;     // z = -1
  coefficients[3 * Trajectory::kCoefficients] = 0.2;
  coefficients[3 * Trajectory::kCoefficients + 1] = 0.5;
  const Trajectory turning = Trajectory::piecewise_polynomial({2.0}, coefficients);
  for (TimeSource source : {TimeSource::clock, TimeSource::projection}) {
    ControllerConfig config;
    config.time_source = source;
    Controller controller(turning, config);
    ControlOutput out;
    for (double t : {0.0, 0.5, 1.0, 1.5}) {
      Vec7 z = turning.state(t);
      z[0] += 0.01;
      controller.step(t, z, out);
      CHECK(out.yaw_setpoint == doctest::Approx(0.2 + 0.5 * out.tau));
    }
    Vec7 bad = Vec7::Zero();
    bad[1] = std::nan("");
    controller.step(1.6, bad, out);
    CHECK(out.yaw_setpoint == doctest::Approx(out.z_ref[6]));
  }
}

TEST_CASE("controllers sharing one ManeuverModel fly exactly as independent ones") {
  // Two vehicles from different offsets, each flown twice: by controllers that share one
  // model, and by controllers that build their own. Every output must be bit-identical.
  const VehicleParams vehicle;
  for (TimeSource source : {TimeSource::projection, TimeSource::clock}) {
    for (DisturbanceRejection rejection :
         {DisturbanceRejection::observer, DisturbanceRejection::paper,
          DisturbanceRejection::split_integrator}) {
      ControllerConfig config = config_for(source, Gains::crazyflie());
      config.disturbance_rejection = rejection;
      const Trajectory traj = Trajectory::turn(Vec3(0, 0, -1), 0.0, 1.2, 0.5, 0.8, 0.8, 0.2, 0.5);
      const std::shared_ptr<const ManeuverModel> model = ManeuverModel::make(traj, config);
      Controller shared_a(model), shared_b(model);
      Controller own_a(traj, config), own_b(traj, config);
      // Built once: both read the one model (its projector's table, its arc-length table).
      CHECK(&shared_a.model() == model.get());
      CHECK(&shared_b.model() == model.get());
      CHECK(&shared_a.projector() == &shared_b.projector());
      CHECK(&own_a.projector() != &own_b.projector());
      const Vec3 offset_a(0.03, -0.02, 0.01), offset_b(-0.05, 0.04, 0.02);
      Vec7 xa = traj.state(0.0), xb = traj.state(0.0);
      xa.head<3>() += offset_a;
      xb.head<3>() += offset_b;
      ControlOutput sa, sb, oa, ob;
      int differences = 0;
      bool flights_differ = false;
      for (int k = 0; k < 400; ++k) {
        const double t = 0.01 * k;
        // Interleaved, so that a state kept in the model would leak from one to the other.
        shared_a.step(t, xa, sa);
        shared_b.step(t, xb, sb);
        own_a.step(t, xa, oa);
        own_b.step(t, xb, ob);
        const auto same = [](const ControlOutput& x, const ControlOutput& y) {
          return x.command.as_vector() == y.command.as_vector() && x.tau == y.tau &&
                 x.lyapunov == y.lyapunov && x.integral == y.integral &&
                 x.feedforward == y.feedforward && x.status == y.status;
        };
        differences += !same(sa, oa) + !same(sb, ob);
        flights_differ = flights_differ || !same(sa, sb);
        for (int j = 0; j < 10; ++j) {
          xa = rk4(vehicle, xa, sa.command.as_vector(), 1e-3);
          xb = rk4(vehicle, xb, sb.command.as_vector(), 1e-3);
        }
      }
      CHECK(differences == 0);
      CHECK(flights_differ);  // the two vehicles did fly differently
    }
  }
}

TEST_CASE("a ManeuverModel is immutable: one controller's time source and state stay its own") {
  const auto model = ManeuverModel::make(paper_circle(), ControllerConfig{});
  CHECK(model.use_count() == 1);
  Controller a(model);
  Controller b(model);
  CHECK(model.use_count() > 1);  // held, not copied
  a.set_time_source(TimeSource::clock);
  CHECK(a.time_source() == TimeSource::clock);
  CHECK(a.config().time_source == TimeSource::clock);
  CHECK(b.time_source() == TimeSource::projection);
  CHECK(model->config().time_source == TimeSource::projection);
  CHECK(model->remaining_length(0.0) == 0.0);  // periodic
  const auto line = ManeuverModel::make(Trajectory::line(Vec3(0, 0, -1), Vec3(1, 0, -1), 0.5),
                                        ControllerConfig{});
  CHECK(line->remaining_length(0.0) == doctest::Approx(1.0).epsilon(1e-12));
  CHECK(line->remaining_length(1.0) == doctest::Approx(0.5).epsilon(1e-12));
  CHECK_THROWS_WITH_AS(Controller(std::shared_ptr<const ManeuverModel>()),
                       doctest::Contains("ManeuverModel is null"), std::invalid_argument);
  ControllerConfig bad;
  bad.max_thrust = -1.0;
  CHECK_THROWS_WITH_AS(ManeuverModel::make(paper_circle(), bad),
                       doctest::Contains("max_thrust = -1"), std::invalid_argument);
}

TEST_CASE("the step's Lyapunov value is the dense quadratic form of P_full on the error") {
  // Independent of the step's by-axis sum: the full matrix of lyapunov_metric on
  // [eta; e] (PID) or e (PD), with e = z - z_d(tau) and eta the integrator before the step.
  for (const Gains& gains : {Gains::crazyflie(), Gains::crazyflie_pd()}) {
    const Trajectory traj = Trajectory::turn(Vec3(0, 0, -1), 0.0, 1.2, 0.5, 0.8, 0.8, 0.2, 0.5);
    Controller c(traj, config_for(TimeSource::clock, gains));
    const LyapunovMetric metric = lyapunov_metric(gains);
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> u(-0.3, 0.3);
    Vec3 eta = Vec3::Zero();
    for (int k = 0; k < 50; ++k) {
      const double t = 0.02 * k;
      Vec7 z = traj.state(t);
      for (int i = 0; i < 7; ++i) z[i] += u(rng);
      ControlOutput out;
      c.step(t, z, out);
      Vec7 e = z - out.z_ref;
      e[zi::psi] = wrap_angle(e[zi::psi]);
      Eigen::VectorXd x(metric.P_full.rows());
      if (gains.has_integral())
        x << eta, e;
      else
        x << e;
      const double dense = x.dot(metric.P_full * x);
      CHECK(out.lyapunov == doctest::Approx(dense).epsilon(1e-12));
      eta = out.integral;
    }
  }
}
