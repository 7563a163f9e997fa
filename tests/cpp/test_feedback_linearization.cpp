// Feedback linearization against the paper's model: with the commands applied exactly,
// p'' = mu_p and psi' = mu_psi (Section III).
#include <doctest/doctest.h>

#include "manreg/feedback_linearization.hpp"
#include "manreg/model.hpp"

#include <Eigen/Geometry>
#include <limits>
#include "test_support.hpp"

using namespace manreg;
using manreg_test::uniform;

namespace {

// A random mu that no limit touches: thrust within limits, tilt below max_tilt.
Vec4 admissible_mu(const VehicleParams& v) {
  for (;;) {
    Vec4 mu(uniform(-6, 6), uniform(-6, 6), uniform(-8, 6), uniform(-3, 3));
    const Vec3 F(-mu[0], -mu[1], v.gravity - mu[2]);
    const double tilt = std::atan2(F.head<2>().norm(), F.z());
    const double f = v.mass * F.norm();
    if (F.z() > 0 && tilt < 0.98 * v.max_tilt && f > 1.02 * v.thrust_min() &&
        f < 0.98 * v.thrust_max())
      return mu;
  }
}

}  // namespace

TEST_CASE("feedback linearization gives p'' = mu_p and psi' = mu_psi on the reduced model") {
  const VehicleParams vehicle;
  for (int n = 0; n < 5000; ++n) {
    Vec7 x;
    x << manreg_test::uniform3(-2, 2), manreg_test::uniform3(-3, 3), uniform(-10, 10);
    const Vec4 mu = admissible_mu(vehicle);
    AttitudeCommand u;
    Vec4 applied;
    const Status s = feedback_linearize(vehicle, x[6], mu, u, &applied);
    REQUIRE(s == Status::ok);
    const Vec7 dx = reduced_dynamics(vehicle, x, u.as_vector());
    CHECK((dx.segment<3>(3) - mu.head<3>()).norm() <= 1e-12 * (1 + mu.head<3>().norm()));
    CHECK(dx[6] == doctest::Approx(mu[3]).epsilon(1e-14));
    CHECK((applied - mu).norm() <= 1e-12 * (1 + mu.norm()));
    // Thrust from the paper's eq. (7): f = -m (mu3 - g) / (c phi c theta).
    const double f7 =
        -vehicle.mass * (mu[2] - vehicle.gravity) / (std::cos(u.roll) * std::cos(u.pitch));
    CHECK(u.thrust == doctest::Approx(f7).epsilon(1e-12));
    // The exact map agrees when no limit is active, and the inverse recovers mu.
    AttitudeCommand ue;
    REQUIRE(feedback_linearize_exact(vehicle, x[6], mu, ue) == Status::ok);
    CHECK((ue.as_vector() - u.as_vector()).norm() <= 1e-13);
    CHECK((achieved_virtual_input(vehicle, x[6], u) - mu).norm() <= 1e-12 * (1 + mu.norm()));
  }
}

TEST_CASE("limits are reported, finite, and what mu_applied says is what the command does") {
  const VehicleParams vehicle;
  SUBCASE("free fall and upward acceleration beyond g clip to minimum thrust") {
    for (double mu3 : {vehicle.gravity, vehicle.gravity + 1e-12, 30.0, 1e9}) {
      AttitudeCommand u;
      Vec4 applied;
      const Status s = feedback_linearize(vehicle, 0.3, Vec4(0.5, -0.2, mu3, 0.1), u, &applied);
      CHECK(has(s, Status::thrust_saturated_low));
      CHECK(u.as_vector().allFinite());
      CHECK(u.thrust >= vehicle.thrust_min() * (1 - 1e-12));
      CHECK(std::cos(u.roll) * std::cos(u.pitch) > 0.0);
    }
  }
  SUBCASE("large horizontal acceleration hits the tilt limit") {
    AttitudeCommand u;
    Vec4 applied;
    const Status s = feedback_linearize(vehicle, 1.0, Vec4(40.0, 25.0, 0.0, 0.0), u, &applied);
    CHECK(has(s, Status::tilt_saturated));
    const double tilt = std::acos(std::cos(u.roll) * std::cos(u.pitch));
    CHECK(tilt <= vehicle.max_tilt + 1e-12);
    // The horizontal direction is kept.
    CHECK(applied[0] * 25.0 - applied[1] * 40.0 == doctest::Approx(0.0).epsilon(1e-9));
  }
  SUBCASE("strong climb saturates the total thrust, direction kept") {
    AttitudeCommand u;
    Vec4 applied;
    const Status s = feedback_linearize(vehicle, 0.0, Vec4(2.0, 0.0, -40.0, 0.0), u, &applied);
    CHECK(has(s, Status::thrust_saturated_high));
    CHECK(u.thrust == doctest::Approx(vehicle.thrust_max()));
  }
  SUBCASE("every clipped command achieves mu_applied exactly") {
    for (int n = 0; n < 2000; ++n) {
      const Vec4 mu(uniform(-100, 100), uniform(-100, 100), uniform(-100, 100), uniform(-5, 5));
      const double yaw = uniform(-4, 4);
      AttitudeCommand u;
      Vec4 applied;
      feedback_linearize(vehicle, yaw, mu, u, &applied);
      REQUIRE(u.as_vector().allFinite());
      CHECK(u.thrust >= vehicle.thrust_min() * (1 - 1e-12));
      CHECK(u.thrust <= vehicle.thrust_max() * (1 + 1e-12));
      CHECK(std::acos(std::cos(u.roll) * std::cos(u.pitch)) <= vehicle.max_tilt + 1e-9);
      CHECK((achieved_virtual_input(vehicle, yaw, u) - applied).norm() <= 1e-9);
    }
  }
  SUBCASE("huge finite input gives a finite command at the limits") {
    // Squares of these overflow to inf; the command must stay finite and inside the limits.
    for (const Vec4& mu : {Vec4(1e200, 0, -1e200, 0), Vec4(-1e300, 1e300, 0, 0),
                           Vec4(0, 0, -1e250, 0), Vec4(1e160, -1e160, 1e170, 1e3)}) {
      AttitudeCommand u;
      Vec4 applied;
      feedback_linearize(vehicle, 0.7, mu, u, &applied);
      CAPTURE(mu.transpose());
      CHECK(u.as_vector().allFinite());
      CHECK(applied.allFinite());
      CHECK(u.thrust <= vehicle.thrust_max() * (1 + 1e-12));
      CHECK(u.thrust >= vehicle.thrust_min() * (1 - 1e-12));
      CHECK(std::acos(std::cos(u.roll) * std::cos(u.pitch)) <= vehicle.max_tilt + 1e-9);
    }
  }
  SUBCASE("the precomputed limits give the same command") {
    const CommandLimits limits(vehicle);
    for (int n = 0; n < 200; ++n) {
      const Vec4 mu(uniform(-30, 30), uniform(-30, 30), uniform(-30, 30), uniform(-2, 2));
      AttitudeCommand a, b;
      CHECK(feedback_linearize(vehicle, 0.4, mu, a) == feedback_linearize(limits, 0.4, mu, b));
      CHECK(a.as_vector() == b.as_vector());
    }
  }
  SUBCASE("non-finite input gives a level hover and invalid_input") {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const double inf = std::numeric_limits<double>::infinity();
    for (const Vec4& mu : {Vec4(nan, 0, 0, 0), Vec4(0, inf, 0, 0), Vec4(0, 0, 0, nan)}) {
      AttitudeCommand u;
      Vec4 applied;
      CHECK(feedback_linearize(vehicle, 0.0, mu, u, &applied) == Status::invalid_input);
      CHECK(u.thrust == doctest::Approx(vehicle.hover_thrust()));
      CHECK(u.roll == 0.0);
      CHECK(applied.allFinite());
    }
    AttitudeCommand u;
    CHECK(feedback_linearize(vehicle, nan, Vec4::Zero(), u) == Status::invalid_input);
    CHECK(u.as_vector().allFinite());
    CHECK(feedback_linearize_exact(vehicle, inf, Vec4::Zero(), u) == Status::invalid_input);
    CHECK(u.as_vector().allFinite());
  }
}

TEST_CASE("rotation conventions: R = Rz Ry Rx, R e3 as in paper eq. 6") {
  for (int n = 0; n < 500; ++n) {
    const double r = uniform(-1.5, 1.5), p = uniform(-1.5, 1.5), y = uniform(-3.1, 3.1);
    const Mat3 R = rotation_from_rpy(r, p, y);
    const Mat3 expected =
        (Eigen::AngleAxisd(y, Vec3::UnitZ()) * Eigen::AngleAxisd(p, Vec3::UnitY()) *
         Eigen::AngleAxisd(r, Vec3::UnitX()))
            .toRotationMatrix();
    CHECK((R - expected).norm() < 1e-14);
    CHECK((R.col(2) - body_z_axis(r, p, y)).norm() < 1e-14);
    CHECK((rpy_from_rotation(R) - Vec3(r, p, y)).norm() < 1e-12);
    const Vec3 w = manreg_test::uniform3(-1, 1), b = manreg_test::uniform3(-1, 1);
    CHECK((hat(w) * b - w.cross(b)).norm() < 1e-15);
  }
}

TEST_CASE("vehicle parameters are validated with the field named") {
  VehicleParams v;
  CHECK_NOTHROW(v.validate());
  v.mass = -1;
  CHECK_THROWS_WITH_AS(v.validate(), doctest::Contains("mass"), std::invalid_argument);
  v = VehicleParams{};
  v.motor_thrust_max = 0.05;  // cannot lift 0.029 kg
  CHECK_THROWS_WITH_AS(v.validate(), doctest::Contains("motor_thrust_max"), std::invalid_argument);
  v = VehicleParams{};
  v.max_tilt = 2.0;
  CHECK_THROWS_WITH_AS(v.validate(), doctest::Contains("max_tilt"), std::invalid_argument);
  v = VehicleParams{};
  v.inertia[2] = std::numeric_limits<double>::quiet_NaN();
  CHECK_THROWS_AS(v.validate(), std::invalid_argument);
}
