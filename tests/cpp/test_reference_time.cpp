// The reference time: the clock, the projection with its rules, and the time laws of flight
// stacks (PX4 time stretching, a leash, the maneuvering update law).
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>

#include "manreg/controller.hpp"
#include "manreg/model.hpp"
#include "test_support.hpp"

using namespace manreg;
using manreg_test::rk4;

namespace {

ControllerConfig law(TimeSource source, const Gains& gains = Gains::crazyflie()) {
  ControllerConfig c;
  c.gains = gains;
  c.time_source = source;
  return c;
}

Trajectory paper_circle() { return Trajectory::circle(Vec3(0, 0, -1), 0.25, 0.1); }

// argmin over a dense grid of one period of ||z - z_d(s)||_P^2, the unwrapped s nearest `near`.
double brute_force_projection(const Controller& c, const Vec7& z, double near) {
  const double T = c.trajectory().duration();
  double best = 0.0, best_cost = std::numeric_limits<double>::infinity();
  for (int i = 0; i < 20000; ++i) {
    const double s = T * i / 20000.0;
    const double cost = c.projector().cost(z, s);
    if (cost < best_cost) best_cost = cost, best = s;
  }
  return best + T * std::round((near - best) / T);
}

}  // namespace

TEST_CASE("time_stretch runs at full rate at zero error") {
  const Trajectory line = Trajectory::line(Vec3(0, 0, -1), Vec3(20, 0, -1), 1.0);
  Controller c(line, law(TimeSource::time_stretch));
  ControlOutput out;
  for (int k = 0; k <= 500; ++k) {
    const double t = 0.01 * k;
    c.step(t, line.state(out.tau), out);  // exactly on the last reference
    CHECK(out.tau == doctest::Approx(t).epsilon(1e-12));
  }
  CHECK(c.reference_time().rate() == 1.0);
}

TEST_CASE("time_stretch slows linearly with the error and stops above its limit") {
  const Trajectory line = Trajectory::line(Vec3(0, 0, -1), Vec3(20, 0, -1), 1.0);
  ControllerConfig config = law(TimeSource::time_stretch);
  config.stretch_xy_error_max = 2.0;  // PX4 MPC_XY_ERR_MAX default
  config.stretch_z_error_max = 1.0;   // PX4 MPC_Z_ERR_MAX default
  struct Case {
    Vec3 offset;
    double rate;
  };
  // Behind the reference by e: rate 1 - e / e_max (0 above); ahead: not stretched.
  for (const Case& k :
       {Case{Vec3(-0.5, 0, 0), 0.75}, Case{Vec3(-1.0, 0, 0), 0.5}, Case{Vec3(0, 1.5, 0), 0.25},
        Case{Vec3(-2.5, 0, 0), 0.0}, Case{Vec3(-3.0, 1.0, 0), 0.0}, Case{Vec3(1.0, 0, 0), 1.0}}) {
    Controller c(line, config);
    ControlOutput out;
    Vec7 z = line.state(0.0);
    c.step(0.0, z, out);
    for (int i = 1; i <= 200; ++i) {
      z = line.state(out.tau);
      z.head<3>() += k.offset;  // the same error every step
      const double tau_before = out.tau;
      c.step(0.01 * i, z, out);
      REQUIRE(out.tau - tau_before == doctest::Approx(k.rate * 0.01).epsilon(1e-9));
    }
    CHECK(out.tau == doctest::Approx(k.rate * 2.0).epsilon(1e-9));
  }
  // Vertically: a reference climbing away from the vehicle, 0.5 m of 1 m behind.
  const Trajectory climb = Trajectory::line(Vec3(0, 0, -1), Vec3(0, 0, -11), 1.0);
  Controller c(climb, config);
  ControlOutput out;
  c.step(0.0, climb.state(0.0), out);
  Vec7 z = climb.state(0.0);
  z[2] += 0.5;  // below the reference (NED: larger z) as it climbs
  c.step(0.01, z, out);
  CHECK(out.tau == doctest::Approx(0.005).epsilon(1e-9));
}

TEST_CASE("time_stretch holds a held vehicle's reference above the limit, tracking does not") {
  // A 2 m error limit on a 0.25 m circle never binds; with 0.1 m it holds the reference.
  ControllerConfig config = law(TimeSource::time_stretch);
  config.stretch_xy_error_max = 0.1;
  const Trajectory traj = paper_circle();
  Controller c(traj, config);
  Vec7 held = traj.state(0.0);
  held.segment<3>(3).setZero();
  ControlOutput out;
  for (double t = 0.0; t <= 5.0; t += 0.01) c.step(t, held, out);
  // rate = 1 - e / e_max: the error approaches the limit and the reference slows to a stop.
  const double lead = (out.z_ref.head<3>() - held.head<3>()).norm();
  CHECK(lead >= 0.095);
  CHECK(lead <= 0.1);
  CHECK(c.reference_time().rate() < 0.05);
}

TEST_CASE("the leash never leads the vehicle's projection by more than its length") {
  const Trajectory traj = paper_circle();
  ControllerConfig config = law(TimeSource::leash, Gains::crazyflie_pd());  // pi of z alone
  config.leash_time = 0.8;
  Controller c(traj, config);
  Vec7 held = traj.state(0.0);
  held.segment<3>(3).setZero();
  ControlOutput out;
  double max_lead = 0.0;
  int fallbacks = 0;
  for (int k = 0; k <= 500; ++k) {  // held 5 s
    c.step(0.01 * k, held, out);
    max_lead = std::max(max_lead, out.tau - brute_force_projection(c, held, out.projection.tau));
    if (k > 0) fallbacks += has(out.status, Status::projection_fallback);
  }
  CHECK(max_lead <= 0.8 + 1e-3);
  CHECK(max_lead >= 0.8 - 1e-3);  // the clock pulled it to the end of its leash
  // pi starts warm from its own last answer, not from tau 0.8 s ahead of it (outside the
  // warm window: every step would fall back to the global search).
  CHECK(out.tau - out.projection.tau == doctest::Approx(0.8).epsilon(1e-6));
  CHECK(fallbacks == 0);
  // Released: the closed loop on the reduced model; the lead stays within the leash and the
  // reference runs at the clock's rate once the vehicle keeps up.
  const VehicleParams vehicle;
  Vec7 x = held;
  const double dt = 1e-3;
  for (int k = 0; k < 10000; ++k) {
    const double t = 5.0 + k * dt;
    c.step(t, x, out);
    REQUIRE(out.tau - out.projection.tau <= 0.8 + 1e-12);
    if (k % 500 == 0)
      CHECK(out.tau - brute_force_projection(c, x, out.projection.tau) <= 0.8 + 1e-3);
    x = rk4(vehicle, x, out.command.as_vector(), dt);
  }
  CHECK(c.reference_time().rate() == doctest::Approx(1.0).epsilon(1e-9));
}

TEST_CASE("after arrival the projection starts warm from pi's own last answer") {
  // After arrival tau runs on with the clock past T: a warm start from tau would lie outside
  // the warm window of pi, and every step would fall back to the global search. From pi's
  // last answer a step falls back only where pi itself jumps further than the window
  // (checked against a dense search). (The leash, where tau leads pi too: the leash test.)
  const Trajectory traj = manreg_test::crazyswarm_figure8();
  Controller c(traj, law(TimeSource::projection));  // PID: pi of z + S eta
  const double T = traj.duration();
  const double window = std::max(4.0 * c.projector().table_spacing(), 0.05);
  double dense_cost = 0.0;
  auto dense = [&](const Vec7& z) {  // argmin of the cost over 20,000 samples of [0, T]
    double best = 0.0;
    dense_cost = std::numeric_limits<double>::infinity();
    for (int i = 0; i <= 20000; ++i) {
      const double s = T * i / 20000.0;
      const double cost = c.projector().cost(z, s);
      if (cost < dense_cost) dense_cost = cost, best = s;
    }
    return best;
  };
  const VehicleParams vehicle;
  Vec7 x = traj.state(0.0);
  x[0] += 0.04;
  ControlOutput out;
  int arrived_steps = 0, fallbacks = 0, jumps = 0;
  double pi_prev = -1.0;
  for (int k = 0; k < 1000; ++k) {
    const Vec7 query = x + c.metric().integral_shift * out.integral;  // eta before the step
    c.step(0.01 * k, x, out);
    if (has(out.status, Status::arrived)) {
      const double pi = dense(query);
      // Within the branch hysteresis: pi keeps its branch until another is that much closer.
      CHECK(out.projection.cost <= dense_cost + c.projector().options().hysteresis_cost);
      ++arrived_steps;
      fallbacks += has(out.status, Status::projection_fallback);
      jumps += pi_prev >= 0.0 && std::abs(pi - pi_prev) > window;
      pi_prev = pi;
    }
    for (int i = 0; i < 10; ++i) x = rk4(vehicle, x, out.command.as_vector(), 1e-3);
  }
  REQUIRE(arrived_steps > 100);
  CHECK(out.tau > T);
  CHECK(fallbacks <= jumps + 1);  // + 1: the step that leaves the end
}

TEST_CASE("the laws that do not project report the cost at their own reference") {
  // (z - z_d(tau))^T P_z (z - z_d(tau)) with the dense P_z, the yaw error wrapped; past the end
  // of a finite maneuver z_d is its end point at rest.
  const Trajectory line = Trajectory::line(Vec3(0, 0, -1), Vec3(3, 1, -2), 1.0);
  for (TimeSource source : {TimeSource::clock, TimeSource::time_stretch, TimeSource::update_law}) {
    Controller c(line, law(source));
    const Mat7& P = c.metric().P_z;
    ControlOutput out;
    for (int k = 0; k <= 600; ++k) {
      const double t = 0.01 * k;
      Vec7 z = line.state(std::min(t, line.duration()));
      z.head<3>() += Vec3(0.1 * std::sin(t), -0.05, 0.02 * std::cos(3 * t));
      z.segment<3>(3) += Vec3(0.2, 0.1 * std::sin(2 * t), -0.1);
      z[6] = 3.0 * std::sin(0.7 * t);
      c.step(t, z, out);
      Vec7 zd = line.state(std::min(out.tau, line.duration()));
      if (out.tau > line.duration()) zd.segment<3>(3).setZero();
      Vec7 e = z - zd;
      e[6] = std::remainder(e[6], 2.0 * kPi);
      REQUIRE(out.projection.tau == out.tau);
      REQUIRE(out.projection.cost == doctest::Approx(e.dot(P * e)).epsilon(1e-12));
    }
    CHECK(out.tau > line.duration());
  }
}

TEST_CASE("the update law's rate is 1 - mu dV/dtau, dV/dtau by finite differences") {
  const Trajectory traj = Trajectory::lemniscate(Vec3(0, 0, -1), 1.0, 0.5, 6.0);
  ControllerConfig config = law(TimeSource::update_law, Gains::crazyflie_pd());  // V = cost
  config.update_gain = 0.02;
  config.update_rate_max = 10.0;
  for (int trial = 0; trial < 20; ++trial) {
    Controller c(traj, config);
    ControlOutput out;
    const double tau0 = manreg_test::uniform(0.5, 5.0);
    c.reset(-tau0);  // the first step is at tau = tau0
    c.step(0.0, traj.state(tau0), out);
    Vec7 z = traj.state(tau0);
    z.head<6>() += Eigen::Matrix<double, 6, 1>::Random() * 0.1;
    const double h = 1e-6, s = tau0 + 0.01;  // the gradient at the clock's prediction
    const double dV = (c.projector().cost(z, s + h) - c.projector().cost(z, s - h)) / (2 * h);
    const double expected = std::min(std::max(1.0 - config.update_gain * dV, 0.0), 10.0);
    c.step(0.01, z, out);
    CHECK(c.reference_time().rate() == doctest::Approx(expected).epsilon(1e-6));
    CHECK(out.tau == doctest::Approx(tau0 + 0.01 * expected).epsilon(1e-9));
  }
}

TEST_CASE("the update law converges on an undisturbed flight") {
  const Trajectory traj = paper_circle();
  Controller c(traj, law(TimeSource::update_law, Gains::crazyflie_pd()));
  const VehicleParams vehicle;
  Vec7 x = traj.state(0.0);
  x.head<3>() += Vec3(0.05, -0.04, 0.03);
  x.segment<3>(3) += Vec3(-0.05, 0.02, 0.0);
  ControlOutput out;
  const double dt = 1e-3;
  double v0 = 0.0;
  for (int k = 0; k < 15000; ++k) {
    c.step(k * dt, x, out);
    if (k == 0) v0 = out.lyapunov;
    REQUIRE(c.reference_time().rate() >= 0.0);
    x = rk4(vehicle, x, out.command.as_vector(), dt);
  }
  CHECK(out.lyapunov < 1e-6 * v0);
  CHECK(c.reference_time().rate() == doctest::Approx(1.0).epsilon(1e-4));
  CHECK((x.head<3>() - out.z_ref.head<3>()).norm() < 1e-3);
}

TEST_CASE("every time law flies the circle and a finite maneuver without allocating") {
  const Trajectory traj = Trajectory::lemniscate(Vec3(0, 0, -1), 1.0, 0.5, 6.0);
  const Trajectory line = Trajectory::line(Vec3(0, 0, -1), Vec3(1, 0, -1), 0.5);
  for (TimeSource source : {TimeSource::clock, TimeSource::projection, TimeSource::time_stretch,
                            TimeSource::leash, TimeSource::update_law}) {
    CAPTURE(to_string(source));
    for (const Trajectory& tr : {traj, line}) {
      Controller c(tr, law(source));
      const VehicleParams vehicle;
      Vec7 x = tr.state(0.0);
      x.head<3>() += Vec3(0.02, 0.01, -0.01);
      ControlOutput out;
      c.step(0.0, x, out);
      const long before = manreg_test::allocation_count();
      for (int k = 1; k < 12000; ++k) {
        c.step(k * 1e-3, x, out);
        x = rk4(vehicle, x, out.command.as_vector(), 1e-3);
      }
      CHECK(manreg_test::allocation_count() == before);
      CHECK((x.head<3>() - out.z_ref.head<3>()).norm() < 0.01);
      if (!tr.periodic()) CHECK((x.head<3>() - Vec3(1, 0, -1)).norm() < 0.01);
    }
  }
}

TEST_CASE("bad time-law parameters are rejected with the value named") {
  auto rejects = [](auto set, const char* name) {
    ControllerConfig c;
    set(c);
    CHECK_THROWS_WITH_AS(c.validate(), doctest::Contains(name), std::invalid_argument);
  };
  rejects([](ControllerConfig& c) { c.stretch_xy_error_max = -1.0; }, "stretch_xy_error_max = -1");
  rejects([](ControllerConfig& c) { c.stretch_z_error_max = NAN; }, "stretch_z_error_max");
  rejects([](ControllerConfig& c) { c.leash_time = -0.1; }, "leash_time = -0.1");
  rejects([](ControllerConfig& c) { c.update_gain = INFINITY; }, "update_gain = inf");
  rejects([](ControllerConfig& c) { c.update_rate_max = 0.0; }, "update_rate_max = 0");
  rejects([](ControllerConfig& c) { c.time_source = static_cast<TimeSource>(9); },
          "time_source = 9");
}

// ------------------------------------------------------------------------------------------
// The progress rules of the projection, on a ReferenceTime alone (no control law).

namespace {

struct Clocked {
  std::shared_ptr<const ManeuverModel> model;
  ReferenceTime time;
  FlatOutput ref;
  ProjectionResult projection;
  Status status = Status::ok;

  Clocked(const Trajectory& traj, const ControllerConfig& config)
      : model(ManeuverModel::make(traj, config)), time(model, config.reference_time_rules()) {
    time.reset(0.0);
  }
  double next(double t, const Vec7& z) {
    status = Status::ok;
    return time.next(model->projector(), t, z, Vec3::Zero(), ref, projection, status);
  }
};

// A 1 m line along x at 0.5 m/s (T = 2 s): pi of a point on it at rest is where it is.
Trajectory unit_line() { return Trajectory::line(Vec3(0, 0, -1), Vec3(1, 0, -1), 0.5); }

}  // namespace

TEST_CASE("at a rest start the warm projection neither crawls nor falls back") {
  // The figure8 starts at rest (z_d' ~ tau^3): from the rest rule's tau, Newton on g ~ tau^2
  // halved its step each iteration, never met its tolerance and fell back to the global
  // search (80 evaluations) for the first dozen steps. The start is now tried as soon as the
  // steps shrink linearly. Answers within the branch hysteresis of a dense search.
  const Trajectory traj = manreg_test::crazyswarm_figure8();
  Controller c(traj, law(TimeSource::projection, Gains::crazyflie_pd()));
  const double T = traj.duration();
  const VehicleParams vehicle;
  Vec7 x = traj.state(0.0);
  x.head<3>() += Vec3(0.03, -0.02, 0.02);
  ControlOutput out;
  int at_rest = 0, costly = 0;
  for (int k = 0; k < 60; ++k) {
    c.step(0.01 * k, x, out);
    if (k > 0 && has(out.status, Status::reference_at_rest)) {
      ++at_rest;
      costly += out.projection.evaluations > 12;
      double dense = std::numeric_limits<double>::infinity();
      for (int i = 0; i <= 20000; ++i)
        dense = std::min(dense, c.projector().cost(x, T * i / 20000.0));
      CHECK(out.projection.cost <= dense + c.projector().options().hysteresis_cost);
    }
    for (int i = 0; i < 10; ++i) x = rk4(vehicle, x, out.command.as_vector(), 1e-3);
  }
  CHECK(at_rest >= 10);
  CHECK(costly == 0);
}

TEST_CASE("reset with the state projects at arming: the first step starts warm, same answer") {
  const Trajectory traj = manreg_test::crazyswarm_figure8();
  for (const TimeSource source : {TimeSource::projection, TimeSource::leash}) {
    for (const double s : {0.0, 1.3, 4.0}) {
      Vec7 z = traj.state(s);
      z.head<3>() += Vec3(0.03, -0.02, 0.02);
      Controller cold(traj, law(source));
      Controller armed(traj, law(source));
      CHECK(armed.reset(2.0, z) == Status::ok);
      cold.reset(2.0);
      ControlOutput a, b;
      cold.step(2.0, z, a);
      armed.step(2.0, z, b);
      CAPTURE(s);
      // The same pi (within Newton's tolerance), the first step a warm one.
      CHECK(std::abs(b.projection.tau - a.projection.tau) <= 1e-6);
      CHECK(b.projection.cost <= a.projection.cost * (1.0 + 1e-9) + 1e-15);
      if (s == 0.0) CHECK(a.projection.evaluations > 20);  // the global search at a rest start
      CHECK(b.projection.evaluations <= 12);
      CHECK(b.command.thrust == doctest::Approx(a.command.thrust).epsilon(1e-6));
      CHECK(b.command.roll == doctest::Approx(a.command.roll).epsilon(1e-6).scale(1e-3));
    }
  }
  Controller c(traj, law(TimeSource::projection));
  Vec7 bad = traj.state(0.0);
  bad[2] = std::numeric_limits<double>::quiet_NaN();
  CHECK(c.reset(0.0, bad) == Status::invalid_input);
  ControlOutput out;
  c.step(0.0, traj.state(0.0), out);  // searches globally itself
  CHECK(std::abs(out.projection.tau) <= 1e-6);
  // The clock law has nothing to project: the reset is the plain one.
  Controller clock(traj, law(TimeSource::clock));
  CHECK(clock.reset(0.0, traj.state(0.0)) == Status::ok);
}

TEST_CASE("rest speed: at a rest start tau keeps up with the clock, without the rule it stays") {
  const Trajectory traj = Trajectory::turn(Vec3(0, 0, -1), 0.0, 1.2, 0.5, 0.8, 0.8, 0.2, 0.5);
  const Vec7 z = traj.state(0.0);  // held at the start, at rest: pi(z) = 0
  for (double rest_speed : {0.02, 0.0}) {
    ControllerConfig config = law(TimeSource::projection);
    config.rest_speed = rest_speed;
    Clocked c(traj, config);
    double tau = 0.0;
    for (int k = 0; k <= 20; ++k) {
      tau = c.next(0.01 * k, z);
      if (rest_speed > 0.0 && k > 0) CHECK(has(c.status, Status::reference_at_rest));
    }
    CAPTURE(rest_speed);
    if (rest_speed > 0.0)
      CHECK(tau == doctest::Approx(0.2).epsilon(1e-12));  // the clock's 20 steps of 10 ms
    else
      CHECK(tau < 1e-3);
  }
}

TEST_CASE("max rewind: pi is searched after the furthest tau reached minus max_rewind") {
  const Trajectory traj = unit_line();
  for (double rewind : {0.5, std::numeric_limits<double>::infinity()}) {
    ControllerConfig config = law(TimeSource::projection);
    config.max_rewind = rewind;
    config.arrival_radius = 0.0;
    Clocked c(traj, config);
    for (int k = 0; k <= 15; ++k) c.next(0.1 * k, traj.state(0.1 * k));  // flown to tau = 1.5
    // Pushed back to p_d(0.2) = 0.1 m from the start, at the reference speed.
    const double tau = c.next(1.6, traj.state(0.2));
    CAPTURE(rewind);
    if (std::isfinite(rewind)) {
      // The cost grows away from 0.2, so the best tau of [1.0, T] is its start.
      CHECK(tau == doctest::Approx(1.5 - rewind).epsilon(1e-9));
      CHECK(has(c.status, Status::rewind_held));
    } else {
      CHECK(tau == doctest::Approx(0.2).epsilon(1e-7));
      CHECK_FALSE(has(c.status, Status::rewind_held));
    }
  }
}

TEST_CASE("arrival: held within arrival_radius of the end, tau runs on with the clock") {
  const Trajectory traj = unit_line();  // ends at 0.5 m/s: no rest rule at its end
  const Vec3 end = traj.state(traj.duration()).head<3>();
  for (double radius : {0.05, 0.0}) {
    ControllerConfig config = law(TimeSource::projection);
    config.arrival_radius = radius;
    Clocked c(traj, config);
    for (int k = 0; k <= 18; ++k) c.next(0.1 * k, traj.state(0.1 * k));
    // Held 3 cm short of the end with the reference's velocity: pi(z) = T - 0.06 s.
    const Vec7 z = traj.state(traj.duration() - 0.06);
    REQUIRE((z.head<3>() - end).norm() == doctest::Approx(0.03).epsilon(1e-12));
    const double pi = c.next(1.9, z);
    CHECK(pi == doctest::Approx(traj.duration() - 0.06).epsilon(1e-9));
    double tau = pi;
    for (int k = 1; k <= 10; ++k) tau = c.next(1.9 + 0.01 * k, z);
    CAPTURE(radius);
    CHECK(c.time.arrived() == (radius > 0.0));
    if (radius > 0.0) {
      CHECK(has(c.status, Status::arrived));
      CHECK(tau == doctest::Approx(pi + 0.1).epsilon(1e-9));  // 10 steps of the clock
      CHECK(c.time.remaining_length(tau) == doctest::Approx(c.model->remaining_length(tau)));
    } else {
      CHECK(tau == doctest::Approx(pi).epsilon(1e-9));  // pi(z) alone: held where it is
    }
  }
}

TEST_CASE(
    "branch hysteresis: the projector's cost is that of the position error along the lightest "
    "axis") {
  const LyapunovMetric metric = lyapunov_metric(Gains::crazyflie());
  const double lightest = std::min({metric.P_z(0, 0), metric.P_z(1, 1), metric.P_z(2, 2)});
  ProjectorOptions options;
  options.hysteresis_cost = 0.0;
  CHECK(with_branch_hysteresis(options, 0.05, metric).hysteresis_cost ==
        doctest::Approx(0.0025 * lightest).epsilon(1e-15));
  options.hysteresis_cost = 1.0;  // a larger one is kept
  CHECK(with_branch_hysteresis(options, 0.05, metric).hysteresis_cost == 1.0);
  // The model's projector is built with it.
  ControllerConfig config;
  config.branch_hysteresis = 0.1;
  const auto model = ManeuverModel::make(unit_line(), config);
  CHECK(model->projector().options().hysteresis_cost ==
        doctest::Approx(std::max(config.projector.hysteresis_cost,
                                 0.01 * model->metric().P_z.diagonal().head<3>().minCoeff())));
}
