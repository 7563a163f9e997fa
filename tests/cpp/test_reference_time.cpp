// The reference time: the clock, the projection with its rules, and the time laws of flight
// stacks (PX4 time stretching, a leash, the maneuvering update law).
#include <doctest/doctest.h>

#include <cmath>
#include <limits>

#include "manreg/controller.hpp"
#include "manreg/model.hpp"
#include "test_support.hpp"

using namespace manreg;

namespace {

ControllerConfig law(TimeSource source, const Gains& gains = Gains::crazyflie()) {
  ControllerConfig c;
  c.gains = gains;
  c.time_source = source;
  return c;
}

Trajectory paper_circle() { return Trajectory::circle(Vec3(0, 0, -1), 0.25, 0.1); }

Vec7 rk4(const VehicleParams& v, const Vec7& x, const Vec4& u, double dt) {
  const Vec7 k1 = reduced_dynamics(v, x, u);
  const Vec7 k2 = reduced_dynamics(v, x + 0.5 * dt * k1, u);
  const Vec7 k3 = reduced_dynamics(v, x + 0.5 * dt * k2, u);
  const Vec7 k4 = reduced_dynamics(v, x + dt * k3, u);
  return x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4);
}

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
  struct Case { Vec3 offset; double rate; };
  // Behind the reference by e: rate 1 - e / e_max (0 above); ahead: not stretched.
  for (const Case& k : {Case{Vec3(-0.5, 0, 0), 0.75}, Case{Vec3(-1.0, 0, 0), 0.5},
                        Case{Vec3(0, 1.5, 0), 0.25}, Case{Vec3(-2.5, 0, 0), 0.0},
                        Case{Vec3(-3.0, 1.0, 0), 0.0}, Case{Vec3(1.0, 0, 0), 1.0}}) {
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
  for (int k = 0; k <= 500; ++k) {  // held 5 s
    c.step(0.01 * k, held, out);
    max_lead = std::max(max_lead, out.tau - brute_force_projection(c, held, out.projection.tau));
  }
  CHECK(max_lead <= 0.8 + 1e-3);
  CHECK(max_lead >= 0.8 - 1e-3);  // the clock pulled it to the end of its leash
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
  rejects([](ControllerConfig& c) { c.time_source = static_cast<TimeSource>(9); }, "time_source = 9");
}
