// Rotor drag in the simulator and the controller's disturbance rejection
// (ControllerConfig.disturbance_rejection), checked against closed forms.
#include <doctest/doctest.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <type_traits>

#include "manreg/controller.hpp"
#include "manreg/simulator.hpp"
#include "test_support.hpp"

using namespace manreg;

namespace {

Trajectory circle() { return Trajectory::circle(Vec3(0, 0, -1), 0.25, 0.1); }

ControllerConfig config_with(DisturbanceRejection rejection,
                             TimeSource source = TimeSource::projection) {
  ControllerConfig c;
  c.time_source = source;
  c.disturbance_rejection = rejection;
  return c;
}

constexpr DisturbanceRejection kAll[] = {
    DisturbanceRejection::paper, DisturbanceRejection::conditional_integration,
    DisturbanceRejection::split_integrator, DisturbanceRejection::observer};

}  // namespace

TEST_CASE(
    "rotor drag: a hovering vehicle's observer settles on -R D R^T (v - w) / m with D by hand") {
  // Flown on the 0.1 m/s circle; the drag of its own motion is removed by subtracting the same
  // run in still air (the drag is linear in the air velocity).
  const VehicleParams cf{};
  const Vec3 wind_velocity(1.0, -0.5, 0.2);
  // Hand computation: hover thrust m g shared by four rotors, w_i = sqrt(m g / (4 k_eta)).
  const double rotor_speed_sum =
      4.0 * std::sqrt(cf.mass * cf.gravity / (4.0 * cf.thrust_coefficient));
  const Vec3 expected =
      rotor_speed_sum * cf.rotor_drag.cwiseProduct(wind_velocity) / cf.mass;            // m/s^2
  CHECK(rotor_speed_sum * cf.rotor_drag[0] == doctest::Approx(7.21e-3).epsilon(2e-3));  // N s/m

  auto settled_estimate = [&](bool drag, const Vec3& air) {
    SimulatorConfig config;
    config.rotor_drag = drag;
    Wind wind;
    wind.mean = air;
    Simulator sim(circle(), config_with(DisturbanceRejection::observer), config, {wind});
    sim.run(6.0);  // the observer's time constant is 0.25 s
    return sim.control_output().feedforward;
  };
  const Vec3 with_wind = settled_estimate(true, wind_velocity);
  const Vec3 still_air = settled_estimate(true, Vec3::Zero());
  CAPTURE(with_wind.transpose());
  CAPTURE(still_air.transpose());
  // The estimate is the disturbance on p'' = mu + d: the drag force / m (small tilt: 1 %).
  CHECK((with_wind - still_air - expected).norm() < 0.01 * expected.norm());
  // Off by the switch: a Wind of drag_coefficient 0 acts through the isotropic drag instead,
  // c (w - v), so the difference to still air is c w / m.
  const Vec3 off = settled_estimate(false, wind_velocity) - settled_estimate(false, Vec3::Zero());
  const Vec3 isotropic = kIsotropicWindDrag * wind_velocity / cf.mass;
  CAPTURE(off.transpose());
  CHECK((off - isotropic).norm() < 0.02 * isotropic.norm());
}

TEST_CASE("rotor drag scales with the rotor speed: a heavier vehicle (more thrust) drags more") {
  // D ~ sum sqrt(f_i): at 1.21 times the mass the drag per m/s is 1.1 times larger. The
  // estimate is in the controller's (nominal-mass) acceleration units, so it is F / m_nominal:
  // with mu_x = -d_hat_x, d_x = F / m_true + (m_nom / m_true - 1) mu_x settles at F / m_nom.
  const Vec3 air(1.0, 0.0, 0.0);
  auto estimate = [&](double mass_scale, const Vec3& w) {
    Wind wind;
    wind.mean = w;
    ModelMismatch heavier;
    heavier.mass_scale = mass_scale;
    Simulator sim(circle(), config_with(DisturbanceRejection::observer), SimulatorConfig{},
                  {wind, heavier});
    sim.run(6.0);
    return sim.control_output().feedforward;
  };
  const double light = (estimate(1.0, air) - estimate(1.0, Vec3::Zero())).x();
  const double heavy = (estimate(1.21, air) - estimate(1.21, Vec3::Zero())).x();
  CHECK(heavy / light == doctest::Approx(1.1).epsilon(0.005));
}

TEST_CASE("observer on the reduced model: d_hat_k = d (1 - (1 - L dt)^k) exactly") {
  // The plant is the reduced model p'' = mu_applied + d itself, integrated exactly over each
  // step with the controller's mu_applied held: then v_{k+1} - v_k = dt (mu_applied + d), and
  // the observer's estimate follows the first-order recursion in closed form.
  const Trajectory traj = circle();
  const ControllerConfig config = config_with(DisturbanceRejection::observer);
  Controller c(traj, config);
  const Vec3 d(0.0, 0.0, 0.6);  // across the (horizontal) path: not bounded by along_path_limit
  const double dt = 0.01, L = config.observer_bandwidth;
  Vec7 z = traj.state(0.0);
  ControlOutput out;
  for (int k = 0; k <= 300; ++k) {
    c.step(k * dt, z, out);
    // Step k has made k updates (the first step none).
    const Vec3 expected = d * (1.0 - std::pow(1.0 - L * dt, k));
    REQUIRE((out.feedforward - expected).norm() < 1e-9);
    const Vec3 a = out.mu_applied.head<3>() + d;
    z.segment<3>(zi::p) += dt * z.segment<3>(zi::v) + 0.5 * dt * dt * a;
    z.segment<3>(zi::v) += dt * a;
  }
  CHECK((out.feedforward - d).norm() < 1e-4);
}

TEST_CASE(
    "held still, the along-path feedforward stays within along_path_limit, the reference stays") {
  const Trajectory traj = circle();
  for (DisturbanceRejection r :
       {DisturbanceRejection::split_integrator, DisturbanceRejection::observer}) {
    const ControllerConfig config = config_with(r);
    Controller c(traj, config);
    Vec7 held = traj.state(0.0);
    held.segment<3>(zi::v).setZero();
    ControlOutput out;
    double largest_along = 0.0;
    for (double t = 0.0; t <= 20.0; t += 0.01) {
      c.step(t, held, out);
      const Vec3 tangent = out.z_ref.segment<3>(zi::v).normalized();
      largest_along = std::max(largest_along, std::abs(tangent.dot(out.feedforward)));
      REQUIRE((out.feedforward.array().abs() <= config.feedforward_limit.array() + 1e-12).all());
    }
    CAPTURE(static_cast<int>(r));
    CHECK(largest_along <= config.along_path_limit + 1e-12);
    CHECK(largest_along > 0.9 * config.along_path_limit);  // the bound is what stops it
    CHECK((out.z_ref.head<3>() - held.head<3>()).norm() < 0.01);
  }
}

TEST_CASE("conditional integration: no integration far from the path, paper integrates anyway") {
  const Trajectory traj = circle();
  Vec7 far = traj.state(0.0);
  far.head<3>() += Vec3(0.0, 0.0, 0.2);  // 0.2 m below: outside integration_band
  for (DisturbanceRejection r : kAll) {
    Controller c(traj, config_with(r, TimeSource::clock));
    ControlOutput out;
    for (int k = 0; k < 100; ++k) c.step(0.01 * k, far, out);
    CAPTURE(static_cast<int>(r));
    if (r == DisturbanceRejection::paper) {
      CHECK(out.integral.z() > 0.15);  // ~0.2 m for 1 s
    } else {
      CHECK(out.integral.norm() == 0.0);
      if (r == DisturbanceRejection::observer) CHECK(out.feedforward.norm() == 0.0);
    }
  }
}

TEST_CASE("every disturbance_rejection: the step is noexcept and allocates nothing") {
  static_assert(noexcept(std::declval<Controller&>().step(0.0, std::declval<const Vec7&>(),
                                                          std::declval<ControlOutput&>())));
  const Trajectory traj = Trajectory::lemniscate(Vec3(0, 0, -1), 1.0, 0.5, 6.0);
  for (DisturbanceRejection r : kAll) {
    for (TimeSource source : {TimeSource::clock, TimeSource::projection}) {
      Controller c(traj, config_with(r, source));
      ControlOutput out;
      Vec7 z = traj.state(0.0);
      c.step(0.0, z, out);
      const long before = manreg_test::allocation_count();
      for (int k = 1; k < 2000; ++k) {
        const double t = 0.01 * k;
        z = traj.state(t);
        z.head<3>() += Vec3(0.01 * std::sin(t), 0.02, -0.01);
        c.step(t, z, out);
        REQUIRE(out.command.as_vector().allFinite());
      }
      CHECK(manreg_test::allocation_count() == before);
    }
  }
}

TEST_CASE("bad disturbance-rejection settings are rejected with the value named") {
  const auto rejects = [](auto change, const char* what) {
    ControllerConfig c;
    change(c);
    CHECK_THROWS_WITH_AS(Controller(circle(), c), doctest::Contains(what), std::invalid_argument);
  };
  rejects([](ControllerConfig& c) { c.observer_bandwidth = 0.0; }, "observer_bandwidth = 0");
  rejects([](ControllerConfig& c) { c.observer_bandwidth = std::nan(""); }, "observer_bandwidth");
  rejects([](ControllerConfig& c) { c.along_path_limit = -1.0; }, "along_path_limit = -1");
  rejects([](ControllerConfig& c) { c.feedforward_limit[1] = 0.0; }, "feedforward_limit[1] = 0");
  rejects([](ControllerConfig& c) { c.integration_band = 0.0; }, "integration_band = 0");
  rejects(
      [](ControllerConfig& c) { c.disturbance_rejection = static_cast<DisturbanceRejection>(9); },
      "disturbance_rejection = 9");
  VehicleParams v;
  v.rotor_drag[2] = -1e-7;
  CHECK_THROWS_WITH_AS(v.validate(), doctest::Contains("rotor_drag[2]"), std::invalid_argument);
  v = VehicleParams{};
  v.thrust_coefficient = 0.0;
  CHECK_THROWS_WITH_AS(v.validate(), doctest::Contains("thrust_coefficient"),
                       std::invalid_argument);
}
