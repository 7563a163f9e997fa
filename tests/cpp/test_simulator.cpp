// The simulator: rigid body, mixer, attitude loop, disturbances, closed loop, crash, log.
// References: conservation laws, closed forms (free fall, first-order lag, Coulomb friction),
// cross products over the motor positions, the firmware's mixer formula.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "manreg/attitude_controller.hpp"
#include "manreg/disturbance.hpp"
#include "manreg/flight_metrics.hpp"
#include "manreg/mixer.hpp"
#include "manreg/model.hpp"
#include "manreg/simulator.hpp"
#include "test_support.hpp"

using namespace manreg;

namespace {

Trajectory paper_circle() { return Trajectory::circle(Vec3(0, 0, -1), 0.25, 0.1); }

ControllerConfig controller_config(TimeSource source, const Gains& gains = Gains::crazyflie()) {
  ControllerConfig c;
  c.time_source = source;
  c.gains = gains;
  return c;
}

Vec3 row3(const std::vector<double>& c, int k) { return {c[3 * k], c[3 * k + 1], c[3 * k + 2]}; }

template <typename T>
bool same_bits(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() &&
         (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

bool same_log(const SimLog& a, const SimLog& b) {
  return same_bits(a.t, b.t) && same_bits(a.p, b.p) && same_bits(a.v, b.v) &&
         same_bits(a.rpy, b.rpy) && same_bits(a.omega, b.omega) && same_bits(a.tau, b.tau) &&
         same_bits(a.thrust_cmd, b.thrust_cmd) && same_bits(a.roll_cmd, b.roll_cmd) &&
         same_bits(a.motor_forces, b.motor_forces) &&
         same_bits(a.disturbance_force, b.disturbance_force) && same_bits(a.status, b.status);
}

// Motor positions (FRD) and spin signs of the Crazyflie, for an independent wrench.
Vec4 wrench_by_cross_products(const VehicleParams& v, const Vec4& f) {
  const double d = v.arm_length / std::sqrt(2.0);
  const Vec3 position[4] = {{d, d, 0}, {-d, d, 0}, {-d, -d, 0}, {d, -d, 0}};
  const double spin[4] = {1, -1, 1, -1};  // reaction torque about body z per newton / c
  Vec4 w = Vec4::Zero();
  for (int i = 0; i < 4; ++i) {
    const Vec3 force(0, 0, -f[i]);
    const Vec3 torque = position[i].cross(force) + Vec3(0, 0, spin[i] * v.thrust_to_torque * f[i]);
    w[0] += f[i];
    w.tail<3>() += torque;
  }
  return w;
}

}  // namespace

// ------------------------------------------------------------------------------------------
// Rigid body

TEST_CASE("rigid body: hovering at the trim thrust stays put") {
  const VehicleParams vehicle;
  RigidBody body(vehicle);
  RigidBodyState x;
  x.p = Vec3(0.3, -0.2, -1.0);
  x.R = rotation_from_rpy(0.0, 0.0, 0.7);
  body.set_state(x);
  for (int k = 0; k < 5000; ++k) body.step(1e-3, vehicle.mass * vehicle.gravity, Vec3::Zero());
  const RigidBodyState y = body.state();
  CHECK((y.p - x.p).norm() < 1e-9);
  CHECK(y.v.norm() < 1e-9);
  CHECK((y.R - x.R).cwiseAbs().maxCoeff() < 1e-12);
  CHECK(y.omega.norm() == 0.0);
}

TEST_CASE("rigid body: torque-free rotation keeps R I omega and the energy") {
  VehicleParams vehicle;
  vehicle.inertia = Vec3(1.0e-5, 2.0e-5, 2.6e-5);  // asymmetric: omega precesses
  RigidBody body(vehicle);
  RigidBodyState x;
  x.R = rotation_from_rpy(0.3, -0.2, 1.0);
  x.omega = Vec3(4.0, -3.0, 6.0);
  auto drift = [&](double dt, double duration) {
    body.set_state(x);
    const Vec3 L0 = body.angular_momentum();
    const double E0 = body.rotational_energy();
    const int n = static_cast<int>(std::lround(duration / dt));
    for (int k = 0; k < n; ++k) body.step(dt, 0.0, Vec3::Zero());
    return std::make_pair((body.angular_momentum() - L0).norm() / L0.norm(),
                          std::abs(body.rotational_energy() - E0) / E0);
  };
  const auto [dL, dE] = drift(1e-3, 5.0);
  CHECK(dL < 1e-8);
  CHECK(dE < 1e-8);
  // Not a conservative accident: the body really tumbles, and the drift is RK4's (order 4).
  CHECK((body.state().omega - x.omega).norm() > 0.5);
  const double dL2 = drift(2e-3, 5.0).first;
  CHECK(dL2 > 8.0 * dL);
  CHECK(dL2 < 1e-6);
  // R stays a rotation.
  const Mat3 R = body.state().R;
  CHECK((R.transpose() * R - Mat3::Identity()).cwiseAbs().maxCoeff() < 1e-14);
}

TEST_CASE("rigid body: a free fall under gravity follows g t^2 / 2") {
  const VehicleParams vehicle;
  RigidBody body(vehicle);
  body.set_state(RigidBodyState{});
  for (int k = 0; k < 1000; ++k)
    body.step(1e-3, 0.0, Vec3::Zero(), Vec3(0.0, vehicle.mass * 1.0, 0.0));
  CHECK(body.state().p.z() == doctest::Approx(0.5 * vehicle.gravity).epsilon(1e-12));
  CHECK(body.state().p.y() == doctest::Approx(0.5).epsilon(1e-12));
}

TEST_CASE("rigid body: bad states are rejected") {
  RigidBody body{VehicleParams{}};
  RigidBodyState x;
  x.R(0, 1) = 0.5;
  CHECK_THROWS_AS(body.set_state(x), std::invalid_argument);
  x = RigidBodyState{};
  x.p[1] = std::numeric_limits<double>::quiet_NaN();
  CHECK_THROWS_AS(body.set_state(x), std::invalid_argument);
}

// ------------------------------------------------------------------------------------------
// Mixer

TEST_CASE("mixer: forces -> wrench matches cross products, the firmware formula and round trips") {
  const VehicleParams vehicle;
  const Mixer mixer(vehicle);
  const double d = vehicle.arm_length / std::sqrt(2.0), c = vehicle.thrust_to_torque;
  for (int trial = 0; trial < 200; ++trial) {
    const Vec4 f(manreg_test::uniform(0.0, 0.12), manreg_test::uniform(0.0, 0.12),
                 manreg_test::uniform(0.0, 0.12), manreg_test::uniform(0.0, 0.12));
    const Vec4 w = mixer.wrench_from_forces(f);
    CHECK((w - wrench_by_cross_products(vehicle, f)).norm() < 1e-15);
    CHECK((mixer.forces_from_wrench(w) - f).norm() < 1e-15);
    // crazyflie-firmware power_distribution (FLU torques: tau_y, tau_z flip sign from FRD).
    const double roll = w[1] / (4 * d), pitch = -w[2] / (4 * d), yaw = -w[3] / (4 * c),
                 t = w[0] / 4;
    const Vec4 firmware(t - roll - pitch - yaw, t - roll + pitch + yaw, t + roll + pitch - yaw,
                        t + roll - pitch + yaw);
    CHECK((firmware - f).norm() < 1e-15);
  }
}

TEST_CASE("mixer: mix_forces gives mix's forces and status, and leaves the wrench alone") {
  const VehicleParams vehicle;
  const Mixer mixer(vehicle);
  const Vec4 marker = Vec4::Constant(-7.0);
  for (int trial = 0; trial < 500; ++trial) {
    const double thrust =
        trial == 0 ? std::numeric_limits<double>::quiet_NaN() : manreg_test::uniform(-0.1, 0.6);
    const Vec3 torque(manreg_test::uniform(-6e-3, 6e-3), manreg_test::uniform(-6e-3, 6e-3),
                      manreg_test::uniform(-1.5e-3, 1.5e-3));
    MixerOutput full, forces;
    forces.wrench = marker;
    const MixerStatus s = mixer.mix(thrust, torque, full);
    CHECK(mixer.mix_forces(thrust, torque, forces) == s);
    CHECK(forces.status == s);
    CHECK(forces.forces == full.forces);
    CHECK(forces.wrench == marker);
  }
}

TEST_CASE("mixer: clipping keeps roll/pitch first, then yaw, then moves thrust") {
  const VehicleParams vehicle;
  const Mixer mixer(vehicle);
  const double lo = vehicle.motor_thrust_min, hi = vehicle.motor_thrust_max;
  MixerOutput out;

  SUBCASE("a feasible wrench is reproduced exactly") {
    const Vec3 torque(2e-4, -1e-4, 5e-5);
    CHECK(mixer.mix(0.3, torque, out) == MixerStatus::ok);
    CHECK(out.wrench[0] == doctest::Approx(0.3).epsilon(1e-14));
    CHECK((out.wrench.tail<3>() - torque).norm() < 1e-17);
  }
  SUBCASE("too much thrust: thrust lowered, torques kept, top motor at the limit") {
    const Vec3 torque(5e-4, 3e-4, 0.0);
    CHECK(mixer.mix(0.6, torque, out) == MixerStatus::thrust_lowered);
    CHECK(out.forces.maxCoeff() == doctest::Approx(hi).epsilon(1e-14));
    CHECK((out.wrench.tail<3>() - torque).norm() < 1e-16);
    CHECK(out.wrench[0] < 0.48);
  }
  SUBCASE("zero thrust: raised to keep the torques, bottom motor at idle") {
    const Vec3 torque(-4e-4, 2e-4, 1e-5);
    CHECK(mixer.mix(0.0, torque, out) == MixerStatus::thrust_raised);
    CHECK(out.forces.minCoeff() == doctest::Approx(lo).epsilon(1e-14));
    CHECK((out.wrench.tail<3>() - torque).norm() < 1e-16);
  }
  SUBCASE("huge roll/pitch: scaled along its direction, yaw dropped") {
    const Vec3 torque(0.02, -0.01, 1e-4);
    const MixerStatus s = mixer.mix(0.3, torque, out);
    CHECK(has(s, MixerStatus::roll_pitch_scaled));
    CHECK(has(s, MixerStatus::yaw_reduced));
    CHECK(out.forces.maxCoeff() == doctest::Approx(hi).epsilon(1e-12));
    CHECK(out.forces.minCoeff() == doctest::Approx(lo).epsilon(1e-12));
    CHECK(out.wrench[1] / out.wrench[2] == doctest::Approx(-2.0).epsilon(1e-12));
    CHECK(std::abs(out.wrench[3]) < 1e-18);
  }
  SUBCASE("non-finite input: idle") {
    CHECK(mixer.mix(std::numeric_limits<double>::quiet_NaN(), Vec3::Zero(), out) ==
          MixerStatus::invalid_input);
    CHECK((out.forces.array() == lo).all());
  }
  SUBCASE("random wrenches: limits hold, and each priority is kept whenever it is feasible") {
    const double d = vehicle.arm_length / std::sqrt(2.0), c = vehicle.thrust_to_torque;
    const Vec4 roll_sign(-1, -1, 1, 1), pitch_sign(1, -1, -1, 1), yaw_sign(1, -1, 1, -1);
    auto spread = [](const Vec4& x) { return x.maxCoeff() - x.minCoeff(); };
    for (int trial = 0; trial < 2000; ++trial) {
      const double thrust = manreg_test::uniform(-0.1, 0.6);
      const Vec3 torque(manreg_test::uniform(-6e-3, 6e-3), manreg_test::uniform(-6e-3, 6e-3),
                        manreg_test::uniform(-1.5e-3, 1.5e-3));
      mixer.mix(thrust, torque, out);
      REQUIRE(out.forces.minCoeff() >= lo);
      REQUIRE(out.forces.maxCoeff() <= hi);
      CHECK((out.wrench - mixer.wrench_from_forces(out.forces)).norm() < 1e-15);
      const Vec4 rp = (torque.x() / (4 * d)) * roll_sign + (torque.y() / (4 * d)) * pitch_sign;
      const Vec4 yw = (torque.z() / (4 * c)) * yaw_sign;
      if (spread(rp) <= hi - lo) {
        CHECK(std::abs(out.wrench[1] - torque.x()) < 1e-15);
        CHECK(std::abs(out.wrench[2] - torque.y()) < 1e-15);
        // Yaw kept when it fits; when reduced, a little more would not fit (brute force).
        const double k = out.wrench[3] / torque.z();
        if (spread(rp + yw) <= hi - lo) {
          // Absolute: the forces' rounding (~1e-19 N m) is a large share of a yaw torque near 0.
          CHECK(std::abs(out.wrench[3] - torque.z()) <= 1e-12 * std::abs(torque.z()) + 1e-17);
        } else {
          CHECK(spread(rp + (k + 1e-9) * yw) > hi - lo);
          CHECK(spread(rp + k * yw) <= hi - lo + 1e-15);
        }
        // Thrust: the one nearest to the request within the range the torques leave.
        const Vec4 delta = out.forces - Vec4::Constant(out.wrench[0] / 4);
        // The two bounds can cross by an ulp (the range left is zero): std::clamp needs lo <= hi.
        const double low = lo - delta.minCoeff(), high = hi - delta.maxCoeff();
        const double t = std::clamp(thrust / 4, std::min(low, high), std::max(low, high));
        CHECK(out.wrench[0] == doctest::Approx(4 * t).epsilon(1e-12));
      } else {
        CHECK(out.wrench[1] * torque.y() ==
              doctest::Approx(out.wrench[2] * torque.x()).epsilon(1e-9));
        CHECK(spread(out.forces) == doctest::Approx(hi - lo).epsilon(1e-12));
      }
    }
  }
}

// ------------------------------------------------------------------------------------------
// Attitude loop

TEST_CASE("attitude loop: a step in roll, pitch and yaw rate settles without steady error") {
  const VehicleParams vehicle;
  RigidBody body(vehicle);
  body.set_state(RigidBodyState{});
  AttitudeController attitude(vehicle, AttitudeGains{}, 500.0);
  const Mixer mixer(vehicle);
  const AttitudeCommand command{vehicle.hover_thrust(), 0.2, -0.1, 0.5};
  AttitudeOutput out;
  MixerOutput mixed;
  double peak = 0.0;
  Vec3 rpy_at_3s = Vec3::Zero(), rpy_at_5s = Vec3::Zero();
  double yaw_prev = 0.0, yaw_rate = 0.0;
  for (int k = 0; k < 8000; ++k) {
    const RigidBodyState x = body.state();
    const Vec3 rpy = rpy_from_rotation(x.R);
    if (k % 2 == 0) {
      attitude.step(rpy, x.omega, command, out);
      REQUIRE(out.valid);
      mixer.mix(out.thrust, out.torque, mixed);
      REQUIRE(mixed.status == MixerStatus::ok);
    }
    const Vec4 w = mixer.wrench_from_forces(mixed.forces);
    body.step(1e-3, w[0], w.tail<3>());
    const Vec3 rpy_next = rpy_from_rotation(body.state().R);
    peak = std::max(peak, rpy_next[0]);
    if (k == 2999) rpy_at_3s = rpy_next;
    if (k == 4999) rpy_at_5s = rpy_next;
    yaw_rate = wrap_angle(rpy_next[2] - yaw_prev) / 1e-3;
    yaw_prev = rpy_next[2];
    if (k == 400) CHECK(std::abs(rpy_next[0] - 0.2) < 0.02);  // 90% within 0.4 s
  }
  const Vec3 rpy = rpy_from_rotation(body.state().R);
  // The angle PI (kp 6, ki 3) over a fast rate loop is theta' = kp e + ki int e: poles of
  // s^2 + 6 s + 3, the slow one at 3 - sqrt(6) nearly cancelled by the PI zero at -0.5. So a
  // few percent overshoot, then a tail decaying as exp(-(3 - sqrt 6) t) down to no error.
  CHECK(peak < 0.2 * 1.1);
  CHECK(std::abs(rpy_at_3s[0] - 0.2) < 0.03 * 0.2);
  CHECK(std::abs(rpy_at_3s[1] + 0.1) < 0.03 * 0.1);
  const double slow = 3.0 - std::sqrt(6.0);
  CHECK((rpy_at_5s[0] - 0.2) / (rpy_at_3s[0] - 0.2) ==
        doctest::Approx(std::exp(-2.0 * slow)).epsilon(0.1));
  CHECK((rpy[0] - 0.2) / (rpy_at_3s[0] - 0.2) ==
        doctest::Approx(std::exp(-5.0 * slow)).epsilon(0.1));
  CHECK((rpy[1] + 0.1) / (rpy_at_3s[1] + 0.1) ==
        doctest::Approx(std::exp(-5.0 * slow)).epsilon(0.1));
  CHECK(std::abs(rpy[0] - 0.2) < 2e-3 * 0.2);
  CHECK(yaw_rate == doctest::Approx(0.5).epsilon(1e-3));  // psi', not omega_z
  CHECK(std::abs(body.state().omega.z() - 0.5) > 0.005);
}

TEST_CASE("attitude loop: given the sines and cosines of roll and pitch, the same loop") {
  const VehicleParams vehicle;
  AttitudeController with_angles(vehicle, AttitudeGains{}, 500.0);
  AttitudeController with_trig(vehicle, AttitudeGains{}, 500.0);
  AttitudeOutput a, b;
  for (int k = 0; k < 50; ++k) {
    // Roll over the whole circle, pitch over (-pi/2, pi/2), a yaw rate and a moving command.
    const Vec3 rpy(-3.1 + 0.124 * k, 1.5 * std::sin(0.3 * k), 0.2 * k);
    const Vec3 omega(0.3 * std::cos(k), -0.2, 0.1 * k);
    const AttitudeCommand command{0.3, 0.1 * std::sin(k), -0.05, 0.4};
    const Vec4 trig(std::sin(rpy[0]), std::cos(rpy[0]), std::sin(rpy[1]), std::cos(rpy[1]));
    with_angles.step(rpy, omega, command, a);
    with_trig.step(rpy, trig, omega, command, b);
    CAPTURE(k);
    CHECK(b.rate_setpoint == a.rate_setpoint);
    CHECK(b.torque == a.torque);
    CHECK(b.valid);
  }
  // The sines and cosines are the ones used: a different pitch's give different body rates.
  const Vec3 rpy(0.2, 0.3, 0.0);
  const AttitudeCommand command{0.3, 0.0, 0.0, 1.0};
  with_angles.step(rpy, Vec3::Zero(), command, a);
  with_trig.step(rpy, Vec4(std::sin(0.2), std::cos(0.2), std::sin(0.5), std::cos(0.5)),
                 Vec3::Zero(), command, b);
  CHECK(b.rate_setpoint[0] == doctest::Approx(a.rate_setpoint[0] + std::sin(0.3) - std::sin(0.5)));
}

TEST_CASE("attitude loop: torque = I alpha + omega x I omega, bad input gives zero torque") {
  const VehicleParams vehicle;
  AttitudeController attitude(vehicle, AttitudeGains{}, 500.0);
  AttitudeOutput out;
  const Vec3 omega(1.0, -2.0, 3.0);
  attitude.step(Vec3(0.1, 0.05, 0.3), omega, AttitudeCommand{0.3, 0.0, 0.0, 0.0}, out);
  const Vec3 I = vehicle.inertia;
  CHECK(
      (out.torque - (I.cwiseProduct(out.angular_acceleration) + omega.cross(I.cwiseProduct(omega))))
          .norm() < 1e-15);
  CHECK(out.thrust == 0.3);
  attitude.step(Vec3(std::numeric_limits<double>::quiet_NaN(), 0, 0), omega,
                AttitudeCommand{0.3, 0, 0, 0}, out);
  CHECK_FALSE(out.valid);
  CHECK(out.torque.norm() == 0.0);
  CHECK(out.thrust == 0.3);

  AttitudeGains too_fast;
  too_fast.rate_kp[1] = 600.0;  // T kp > 1 at 500 Hz
  CHECK_THROWS_WITH_AS(AttitudeController(vehicle, too_fast, 500.0),
                       doctest::Contains("rate_kp[1]"), std::invalid_argument);
  AttitudeGains negative;
  negative.attitude_ki[0] = -1.0;
  CHECK_THROWS_WITH_AS(AttitudeController(vehicle, negative, 500.0),
                       doctest::Contains("attitude_ki[0]"), std::invalid_argument);
}

// ------------------------------------------------------------------------------------------
// Closed loop

TEST_CASE("closed loop: hover converges to p_d(0), then the circle is flown with small error") {
  for (TimeSource source : {TimeSource::clock, TimeSource::projection}) {
    for (double lag : {0.0, 0.03}) {
      SimulatorConfig config;
      config.controller_start = 4.0;
      config.motor_time_constant = lag;
      Simulator sim(paper_circle(), controller_config(source), config);
      RigidBodyState x0 = sim.state();
      const Vec3 p_d0 = x0.p;
      x0.p += Vec3(0.05, -0.03, 0.04);
      sim.reset(x0);
      const SimLog log = sim.run(24.0);
      REQUIRE_FALSE(log.crashed);
      double hover_error = 0.0, circle_error = 0.0, radius_error = 0.0;
      for (int k = 0; k < log.size(); ++k) {
        const Vec3 p = row3(log.p, k);
        if (log.t[k] > 3.0 && log.t[k] < 4.0)
          hover_error = std::max(hover_error, (p - p_d0).norm());
        if (log.t[k] > 10.0) {
          circle_error = std::max(circle_error, (p - row3(log.p_ref, k)).norm());
          radius_error = std::max(
              radius_error, std::abs(Vec2(p.x(), p.y()).norm() - 0.25) + std::abs(p.z() + 1.0));
        }
      }
      CAPTURE(static_cast<int>(source));
      CAPTURE(lag);
      CHECK(hover_error < 5e-3);
      CHECK(circle_error < 5e-3);
      CHECK(radius_error < 5e-3);
      // It did go round: the angle swept in 20 s at 0.1 m/s on r = 0.25 is 8 rad.
      CHECK(row3(log.p, log.size() - 1).head<2>().norm() == doctest::Approx(0.25).epsilon(0.02));
    }
  }
}

TEST_CASE(
    "closed loop: commands are held between controller updates, motors between attitude updates") {
  Simulator sim(paper_circle(), controller_config(TimeSource::projection), SimulatorConfig{});
  RigidBodyState x0 = sim.state();
  x0.p += Vec3(0.05, 0.0, 0.0);
  sim.reset(x0);
  const SimLog log = sim.run(0.5);
  int controller_changes = 0, motor_changes = 0;
  for (int k = 1; k < log.size(); ++k) {
    const bool cmd_changed =
        log.roll_cmd[k] != log.roll_cmd[k - 1] || log.thrust_cmd[k] != log.thrust_cmd[k - 1];
    const bool motors_changed = log.motor_forces[4 * k] != log.motor_forces[4 * (k - 1)];
    if (k % 10 != 0) CHECK_FALSE(cmd_changed);
    if (k % 2 != 0) CHECK_FALSE(motors_changed);
    controller_changes += cmd_changed;
    motor_changes += motors_changed;
  }
  CHECK(controller_changes > 40);
  CHECK(motor_changes > 200);
}

TEST_CASE("the logged and flown attitude is rpy_from_rotation of the state to an ulp or two") {
  // The simulator reads roll and yaw as atan(y / x) where x > 0 (atan2 elsewhere): checked
  // against rpy_from_rotation (atan2, asin) on a tumbling flight through every quadrant of
  // roll and yaw, and on the closed loop's small angles.
  auto check_run = [](Simulator& sim, int steps, double& worst) {
    SimLog log;
    for (int k = 0; k < steps; ++k) {
      // R of the integrated quaternion as the simulator forms it (unit to rounding, not
      // normalized again: that would move R's entries by an ulp of its own).
      const Vec4& q = sim.body_state().q;
      const Vec3 reference =
          rpy_from_rotation(Eigen::Quaterniond(q[0], q[1], q[2], q[3]).toRotationMatrix());
      sim.run(1.0 / sim.config().physics_rate, log);
      REQUIRE(log.size() >= 1);
      const Vec3 logged = row3(log.rpy, 0);
      for (int i = 0; i < 3; ++i) {
        // In ulps of the reference (an angle near +-pi compared across the wrap).
        const double r = reference[i];
        const double ulp = std::nextafter(std::abs(r), 1.0 / 0.0) - std::abs(r);
        const double ulps = std::abs(wrap_angle(logged[i] - r)) / ulp;
        worst = std::max(worst, ulps);
        CHECK(ulps <= 2.0);
      }
    }
  };
  double worst = 0.0;
  SimulatorConfig tumbling;
  tumbling.max_tilt_crash = kPi;
  tumbling.stop_on_crash = false;
  Simulator spin(paper_circle(), controller_config(TimeSource::clock), tumbling);
  RigidBodyState x;
  x.p = Vec3(0.0, 0.0, -1.0);
  x.R = rotation_from_rpy(0.3, -0.2, 2.5);
  x.omega = Vec3(40.0, 3.0, -25.0);
  spin.reset(x);
  check_run(spin, 300, worst);
  Simulator hover(paper_circle(), controller_config(TimeSource::projection));
  check_run(hover, 300, worst);
  MESSAGE("worst error in ulps: " << worst);
}

TEST_CASE("closed loop: mocap latency delays what the outer loop sees by exactly that") {
  SimulatorConfig config;
  config.latency = 0.05;           // 50 physics steps
  config.controller_start = 10.0;  // the hover phase, whose command we can recompute
  const Gains gains = Gains::crazyflie_pd();
  ControllerConfig pd = controller_config(TimeSource::clock, gains);
  pd.disturbance_rejection = DisturbanceRejection::paper;  // no observer: the PD law alone
  Simulator sim(paper_circle(), pd, config);
  RigidBodyState x0 = sim.state();
  const Vec3 p_d0 = x0.p;
  x0.p += Vec3(0.04, -0.02, 0.03);
  sim.reset(x0);
  const SimLog log = sim.run(0.2);
  for (int k = 10; k <= 50; k += 10) CHECK(log.roll_cmd[k] == log.roll_cmd[0]);
  CHECK(log.roll_cmd[60] != log.roll_cmd[0]);
  for (int k = 60; k <= 150; k += 10) {
    const int seen = k - 50;  // the state the controller was given
    const Vec3 e_p = row3(log.p, seen) - p_d0, e_v = row3(log.v, seen);
    Vec4 mu;
    mu << -gains.kp.cwiseProduct(e_p) - gains.kd.cwiseProduct(e_v),
        -gains.kpsi * wrap_angle(log.rpy[3 * seen + 2]);
    AttitudeCommand expected;
    feedback_linearize(VehicleParams{}, log.rpy[3 * seen + 2], mu, expected);
    CHECK(log.roll_cmd[k] == doctest::Approx(expected.roll).epsilon(1e-12));
    CHECK(log.pitch_cmd[k] == doctest::Approx(expected.pitch).epsilon(1e-12));
    CHECK(log.thrust_cmd[k] == doctest::Approx(expected.thrust).epsilon(1e-12));
  }
}

TEST_CASE("the hover phase is a Controller on Trajectory::hover at p_d(0), tau logged as 0") {
  // Displaced and pushed by a steady wind, so the observer and the integrator both work.
  SimulatorConfig config;
  config.controller_start = 1.5;
  Wind wind;
  wind.mean = Vec3(1.0, -0.5, 0.0);
  for (DisturbanceRejection rejection :
       {DisturbanceRejection::observer, DisturbanceRejection::paper}) {
    ControllerConfig cc = controller_config(TimeSource::projection);
    cc.disturbance_rejection = rejection;
    Simulator sim(paper_circle(), cc, config, {wind});
    RigidBodyState x0 = sim.state();
    x0.p += Vec3(0.03, 0.02, -0.02);
    sim.reset(x0);
    const SimLog log = sim.run(1.4);
    // The reference: the same configuration by the clock on a hover at p_d(0), fed the same
    // measurements (no latency, no noise: z is the logged state of each outer-loop step).
    ControllerConfig hover_config = cc;
    hover_config.time_source = TimeSource::clock;
    const Vec7 z0 = paper_circle().state(0.0);
    Controller hover(Trajectory::hover(z0.head<3>(), z0[zi::psi]), hover_config);
    hover.reset(0.0);
    ControlOutput out;
    int steps = 0;
    for (int k = 0; k < log.size(); k += 10) {
      Vec7 z;
      z << row3(log.p, k), row3(log.v, k), wrap_angle(log.rpy[3 * k + 2]);
      hover.step(log.t[k], z, out);
      ++steps;
      CHECK(log.thrust_cmd[k] == out.command.thrust);
      CHECK(log.roll_cmd[k] == out.command.roll);
      CHECK(log.pitch_cmd[k] == out.command.pitch);
      CHECK(log.yaw_rate_cmd[k] == out.command.yaw_rate);
      CHECK(log.lyapunov[k] == out.lyapunov);
      CHECK(log.status[k] == static_cast<std::uint32_t>(out.status));
      CHECK(log.tau[k] == 0.0);
      CHECK(row3(log.p_ref, k) == z0.head<3>());
    }
    CHECK(steps == 140);
    CHECK(out.feedforward.norm() + out.integral.norm() > 1e-3);  // the wind was being rejected
  }
}

TEST_CASE("the hover phase commands no more than max_thrust") {
  // Dropped 30 cm below p_d(0) and falling: the law asks for more than the ceiling.
  SimulatorConfig config;
  config.controller_start = 10.0;
  ControllerConfig cc = controller_config(TimeSource::projection);
  cc.max_thrust = 1.05 * cc.vehicle.hover_thrust();
  Simulator sim(paper_circle(), cc, config);
  RigidBodyState x0 = sim.state();
  x0.p.z() += 0.3;  // NED: below
  x0.v.z() = 0.5;
  sim.reset(x0);
  const SimLog log = sim.run(0.5);
  double peak = 0.0;
  bool saturated = false;
  for (int k = 0; k < log.size(); ++k) {
    peak = std::max(peak, log.thrust_cmd[k]);
    saturated = saturated || has(static_cast<Status>(log.status[k]), Status::thrust_saturated_high);
  }
  CHECK(saturated);
  CHECK(peak <= cc.max_thrust * (1.0 + 1e-12));
  CHECK(peak >= cc.max_thrust * (1.0 - 1e-12));
}

TEST_CASE("motor lag: the thrust relaxes exponentially toward a constant target") {
  SimulatorConfig config;
  config.motor_time_constant = 0.04;
  config.controller_start = 1.0;  // hover law at p_d(0): level, thrust m g while at rest
  ModelMismatch heavy;
  heavy.mass_scale = 1.2;  // motors start at the true trim, the command is the nominal m g
  Simulator sim(paper_circle(), controller_config(TimeSource::clock), config, {heavy});
  const SimLog log = sim.run(0.01);
  const VehicleParams v;
  const double start = 1.2 * v.hover_thrust(), target = v.hover_thrust();
  for (int k = 0; k < 10; ++k) {
    CHECK(log.thrust_cmd[k] == doctest::Approx(target).epsilon(1e-14));
    const double expected = target + (start - target) * std::exp(-log.t[k] / 0.04);
    CHECK(log.thrust[k] == doctest::Approx(expected).epsilon(1e-13));
  }
}

// ------------------------------------------------------------------------------------------
// Disturbances

TEST_CASE("hold: the vehicle stays within a few cm, nearly still, and is released at `end`") {
  for (TimeSource source : {TimeSource::clock, TimeSource::projection}) {
    Hold hold;
    hold.start = 0.5;
    hold.end = 4.0;
    SimulatorConfig config;
    config.controller_start = 1.0;
    Simulator sim(paper_circle(), controller_config(source), config, {hold});
    const Vec3 p0 = sim.state().p;
    const SimLog log = sim.run(6.0);
    REQUIRE_FALSE(log.crashed);
    double max_offset = 0.0, max_speed = 0.0, max_force = 0.0, force_after = 0.0;
    for (int k = 0; k < log.size(); ++k) {
      const double t = log.t[k];
      if (t >= 1.5 && t < 4.0) {
        max_offset = std::max(max_offset, (row3(log.p, k) - p0).norm());
        max_speed = std::max(max_speed, row3(log.v, k).norm());
        max_force = std::max(max_force, row3(log.disturbance_force, k).norm());
      }
      if (t >= 4.0) force_after = std::max(force_after, row3(log.disturbance_force, k).norm());
    }
    CAPTURE(static_cast<int>(source));
    CHECK(max_offset < 0.03);
    CHECK(max_speed < 0.01);
    CHECK(max_force > 0.01);  // the controller was pushing against the hand
    CHECK(max_force <= hold.force_limit);
    CHECK(force_after == 0.0);
    // Released: the vehicle leaves the hold point (tracking rushes, regulation glides).
    CHECK((row3(log.p, log.size() - 1) - p0).norm() > 0.1);
  }
}

TEST_CASE("hold: the force limit bounds the hand") {
  Hold hold;
  hold.start = 0.0;
  hold.end = 1.0;
  hold.point = Vec3(0.25, 0.0, -1.5);  // half a metre below: the spring alone would give 10 N
  hold.force_limit = 0.2;
  Simulator sim(paper_circle(), controller_config(TimeSource::projection), SimulatorConfig{},
                {hold});
  const SimLog log = sim.run(0.5);
  double max_force = 0.0;
  for (int k = 0; k < log.size(); ++k)
    max_force = std::max(max_force, row3(log.disturbance_force, k).norm());
  CHECK(max_force == doctest::Approx(0.2).epsilon(1e-12));
}

TEST_CASE("payload: thread slack then taut, tension >= 0, dragged at kinetic friction") {
  const Trajectory line = Trajectory::line(Vec3(0.5, 0, -1), Vec3(3.5, 0, -1), 0.2);
  const double g = VehicleParams{}.gravity;
  Payload payload;
  payload.friction_coefficient = 0.5;
  ControllerConfig paper_law = controller_config(TimeSource::projection);
  paper_law.disturbance_rejection = DisturbanceRejection::paper;  // which the box slows down
  Simulator sim(line, paper_law, SimulatorConfig{}, {payload});
  const SimLog log = sim.run(10.0);
  REQUIRE_FALSE(log.crashed);
  const Vec3 box0 = row3(log.payload_position, 0);
  CHECK((box0 - Vec3(0.5, 0.0, 0.0)).norm() < 1e-12);  // on the floor below the vehicle
  int first_taut = -1, first_moved = -1, sliding_checked = 0;
  for (int k = 0; k + 1 < log.size(); ++k) {
    const double tension = log.thread_tension[k];
    REQUIRE(tension >= 0.0);
    const Vec3 box = row3(log.payload_position, k);
    // On the floor, but for a sub-millimetre hop when the taut thread jerks it.
    CHECK(box.z() <= 0.0);
    CHECK(box.z() > -2e-3);
    const Vec3 to_vehicle = row3(log.p, k) - box;
    if (tension > 0.0 && first_taut < 0) first_taut = k;
    // Slack: not longer than the thread (a taut thread that rebounds stretches < 0.1 mm).
    if (tension == 0.0) CHECK(to_vehicle.norm() <= payload.thread_length * (1.0 + 1e-4));
    if (tension > 0.0)
      CHECK(to_vehicle.norm() == doctest::Approx(payload.thread_length).epsilon(1e-3));
    const bool moving = (row3(log.payload_position, k + 1) - box).norm() > 0.0;
    if (moving && first_moved < 0) first_moved = k;
    if (moving && log.t[k] > 6.0) {
      // Steady sliding (constant speed): horizontal pull = mu (m g - vertical pull).
      const Vec3 u = to_vehicle.normalized();
      const double pull = tension * u.head<2>().norm();
      const double normal = payload.mass * g + tension * u.z();
      CHECK(pull == doctest::Approx(payload.friction_coefficient * normal).epsilon(0.02));
      ++sliding_checked;
    }
  }
  REQUIRE(first_taut > 0);
  CHECK(log.t[first_taut] > 2.0);  // 0.66 m of slack at 0.2 m/s
  REQUIRE(first_moved > 0);
  CHECK(first_moved >= first_taut);  // nothing moves it while the thread is slack
  CHECK(sliding_checked > 3000);
  CHECK(row3(log.payload_position, log.size() - 1).x() > 0.7);
  CHECK(row3(log.v, log.size() - 1).norm() < 0.18);  // the vehicle is slowed down
  CHECK((row3(log.p, log.size() - 1) - Vec3(row3(log.p, log.size() - 1).x(), 0, -1)).norm() <
        0.03);  // on the path
}

TEST_CASE(
    "payload: static friction holds the box until the pull exceeds mu N, a lift takes it off") {
  // The vehicle moved kinematically (prescribed), the box integrated with explicit Euler from
  // the set's rates: this isolates the contact law.
  Payload payload;
  payload.mass = 0.01;
  payload.friction_coefficient = 0.6;
  payload.thread_length = 0.6;
  const double g = VehicleParams{}.gravity, dt = 1e-3;
  const std::vector<Disturbance> list{payload};
  DisturbanceSet set(list, VehicleParams{}, dt);
  DisturbanceSet::Boxes boxes{}, rates{};
  Vec3 p(0.0, 0.0, -0.5);  // 0.5 m above the box: 0.33 m of horizontal slack
  const Vec3 v(0.002, 0.0, 0.0);
  set.reset(p, boxes);
  int breakaway = -1;
  double last_ratio_stuck = 0.0;
  for (int k = 0; k < 200000 && breakaway < 0; ++k) {
    set.begin_step(k * dt, p, v, boxes);
    const Vec3 box = boxes[0].p;
    const Vec3 d = p - box;
    const double tension = set.thread_tension(0, p, v, boxes);
    const double pull = tension * d.head<2>().norm() / d.norm();
    const double normal = payload.mass * g - tension * (-d.z()) / d.norm();
    DisturbanceWrench w;
    set.evaluate(p, v, Vec3::Zero(), boxes, w, rates);
    boxes[0].p += dt * rates[0].p;
    boxes[0].v += dt * rates[0].v;
    set.end_step(boxes);
    CHECK((w.force - (tension > 0 ? Vec3(-tension * d / d.norm()) : Vec3::Zero())).norm() <
          1e-15);  // toward the box
    if ((boxes[0].p - box).norm() > 0.0 || boxes[0].v.norm() > 0.0) {
      breakaway = k;
      CHECK(pull > payload.friction_coefficient * normal);
    } else {
      CHECK(pull <= payload.friction_coefficient * normal);
      if (tension > 0.0) last_ratio_stuck = pull / (payload.friction_coefficient * normal);
    }
    p += dt * v;
  }
  REQUIRE(breakaway > 0);
  CHECK(last_ratio_stuck > 0.99);  // it held right up to mu N, not before
  CHECK(set.box_contact(0) == BoxContact::sliding);

  // Pull straight up harder than its weight: it leaves the floor.
  set.reset(Vec3(0.0, 0.0, -0.5), boxes);
  const Vec3 up(0.0, 0.0, -0.05);
  p = Vec3(0.0, 0.0, -0.6);  // taut by 0 mm, moving up at 5 cm/s
  for (int k = 0; k < 200; ++k) {
    set.begin_step(k * dt, p, up, boxes);
    DisturbanceWrench w;
    set.evaluate(p, up, Vec3::Zero(), boxes, w, rates);
    boxes[0].p += dt * rates[0].p;
    boxes[0].v += dt * rates[0].v;
    set.end_step(boxes);
    p += dt * up;
  }
  CHECK(set.box_contact(0) == BoxContact::airborne);
  CHECK(boxes[0].p.z() < -1e-3);
}

TEST_CASE("payload: a thread that would start stretched is rejected naming thread_length") {
  Payload payload;
  payload.thread_length = 0.6;  // the vehicle hovers 1 m above the box
  CHECK_THROWS_WITH_AS(
      Simulator(paper_circle(), controller_config(TimeSource::clock), SimulatorConfig{}, {payload}),
      doctest::Contains("thread_length"), std::invalid_argument);
  // A failed reset leaves the simulator as it was.
  Simulator sim(paper_circle(), controller_config(TimeSource::clock), SimulatorConfig{},
                {Payload{}});
  sim.run(0.1);
  const RigidBodyState before = sim.state();
  RigidBodyState far = before;
  far.p.z() = -2.0;  // 2 m above the box on a 1.2 m thread
  CHECK_THROWS_WITH_AS(sim.reset(far), doctest::Contains("thread_length"), std::invalid_argument);
  CHECK(sim.state().p == before.p);
  CHECK(sim.time() == doctest::Approx(0.1));
}

TEST_CASE("wind: linear drag force, the same seed gives the same log, another seed another") {
  Wind wind;
  wind.mean = Vec3(1.0, 0.5, 0.0);
  wind.gust_intensity = 0.5;
  wind.seed = 7;
  wind.drag_coefficient = 7.7e-3;  // an isotropic drag on top of the rotor drag
  SimulatorConfig config;
  config.position_noise = 1e-3;
  config.seed = 3;
  auto run = [&](const Wind& w) {
    Simulator sim(paper_circle(), controller_config(TimeSource::projection), config, {w});
    return sim.run(3.0);
  };
  const SimLog a = run(wind), b = run(wind);
  CHECK(same_log(a, b));
  Wind other = wind;
  other.seed = 8;
  const SimLog c = run(other);
  CHECK_FALSE(same_bits(a.disturbance_force, c.disturbance_force));
  CHECK_FALSE(same_bits(a.p, c.p));
  // Gusts with intensity zero: a constant air velocity, force exactly drag (mean - v).
  Wind steady = wind;
  steady.gust_intensity = 0.0;
  const SimLog s = run(steady);
  for (int k = 0; k < s.size(); k += 97)
    CHECK((row3(s.disturbance_force, k) - steady.drag_coefficient * (steady.mean - row3(s.v, k)))
              .norm() < 1e-17);
}

TEST_CASE("the undisturbed step and the disturbed one agree where the disturbance is nothing") {
  // Without disturbances the RK4 skips their evaluation (a separate, cheaper path); a wind
  // that exerts nothing (no air, no drag) takes the general path. Same log, bit for bit,
  // also with motor lag and mocap noise.
  Wind nothing;
  nothing.drag_coefficient = 0.0;
  for (double lag : {0.0, 0.02}) {
    SimulatorConfig config;
    config.motor_time_constant = lag;
    config.position_noise = 1e-3;
    auto run = [&](std::vector<Disturbance> d) {
      Simulator sim(paper_circle(), controller_config(TimeSource::projection), config, d);
      return sim.run(2.0);
    };
    const SimLog plain = run({}), general = run({nothing});
    CAPTURE(lag);
    CHECK(same_bits(plain.p, general.p));
    CHECK(same_bits(plain.v, general.v));
    CHECK(same_bits(plain.rpy, general.rpy));
    CHECK(same_bits(plain.motor_forces, general.motor_forces));
  }
}

TEST_CASE("normal generator: the ziggurat's strips close and its draws are N(0, 1)") {
  const NormalRng::Ziggurat& z = NormalRng::ziggurat();
  const int layers = NormalRng::kZigguratLayers;
  // Equal strips: the top one, [0, x[N-1]] x [f(x[N-1]), 1], has the area of the others too.
  CHECK(z.x[layers - 1] * (1.0 - z.f[layers - 1]) == doctest::Approx(z.area).epsilon(1e-9));
  // They cover the half bell (area sqrt(pi / 2)) with about 1 % to spare.
  CHECK(z.area * layers > std::sqrt(0.5 * kPi));
  CHECK(z.area * layers < 1.02 * std::sqrt(0.5 * kPi));
  for (int i = 1; i < layers; ++i) REQUIRE(z.x[i + 1] < z.x[i]);

  NormalRng rng(20260);
  const long n = 4000000;
  // Moments, and the empirical CDF on a grid against Phi(x) = erfc(-x / sqrt 2) / 2: the
  // largest gap is a Kolmogorov-Smirnov statistic restricted to the grid.
  const double lo = -6.0, width = 0.01;
  std::vector<long> bins(1200, 0);
  long below = 0, above = 0, beyond_r = 0;
  double m1 = 0, m2 = 0, m3 = 0, m4 = 0;
  for (long k = 0; k < n; ++k) {
    const double x = rng.normal();
    m1 += x, m2 += x * x, m3 += x * x * x, m4 += x * x * x * x;
    const long b = static_cast<long>(std::floor((x - lo) / width));
    if (b < 0) {
      ++below;
    } else if (b >= static_cast<long>(bins.size())) {
      ++above;
    } else {
      ++bins[static_cast<std::size_t>(b)];
    }
    if (std::abs(x) >= NormalRng::kZigguratR) ++beyond_r;
  }
  m1 /= n, m2 /= n, m3 /= n, m4 /= n;
  const double sd = 1.0 / std::sqrt(static_cast<double>(n));
  CHECK(std::abs(m1) < 5.0 * sd);
  CHECK(std::abs(m2 - 1.0) < 5.0 * std::sqrt(2.0) * sd);
  CHECK(std::abs(m3) < 5.0 * std::sqrt(15.0) * sd);
  CHECK(std::abs(m4 - 3.0) < 5.0 * std::sqrt(96.0) * sd);
  auto phi = [](double x) { return 0.5 * std::erfc(-x / std::sqrt(2.0)); };
  double gap = 0.0;
  long cumulative = below;
  for (std::size_t b = 0; b < bins.size(); ++b) {
    cumulative += bins[b];
    const double x = lo + width * static_cast<double>(b + 1);
    gap = std::max(gap, std::abs(static_cast<double>(cumulative) / n - phi(x)));
  }
  CHECK(gap < 1.63 * sd);     // the KS bound at the 1 % level
  CHECK(below + above < 20);  // P(|x| > 6) = 2e-9
  // The tail (2.6e-4 of the draws, sampled apart from the strips): its mass within 5 sigma.
  const double tail = 2.0 * phi(-NormalRng::kZigguratR) * n;
  CHECK(std::abs(static_cast<double>(beyond_r) - tail) < 5.0 * std::sqrt(tail));
  // Far in the tail: P(|x| > 4.5) = 6.8e-6.
  NormalRng again(7);
  long far = 0;
  for (long k = 0; k < n; ++k) far += std::abs(again.normal()) > 4.5 ? 1 : 0;
  const double expected_far = 2.0 * phi(-4.5) * n;
  CHECK(std::abs(static_cast<double>(far) - expected_far) < 5.0 * std::sqrt(expected_far));
}

TEST_CASE("wind gusts: stationary standard deviation and correlation time") {
  Wind wind;
  wind.gust_intensity = 0.8;
  wind.length_scale = 0.05;  // correlation time 0.05 s: many independent samples per run
  wind.drag_coefficient = 1.0;
  wind.seed = 11;
  const std::vector<Disturbance> list{wind};
  DisturbanceSet set(list, VehicleParams{}, 1e-3);
  DisturbanceSet::Boxes boxes{};
  set.reset(Vec3::Zero(), boxes);
  double sum = 0, sum2 = 0, lag_product = 0, prev = 0;
  const int n = 400000;
  for (int k = 0; k < n; ++k) {
    set.begin_step(k * 1e-3, Vec3::Zero(), Vec3::Zero(), boxes);
    const double x = set.air_velocity(0).x();
    sum += x;
    sum2 += x * x;
    if (k > 0) lag_product += x * prev;
    prev = x;
    set.end_step(boxes);
  }
  const double mean = sum / n, var = sum2 / n - mean * mean;
  CHECK(std::abs(mean) < 0.05);
  CHECK(std::sqrt(var) == doctest::Approx(0.8).epsilon(0.05));
  // One-step autocorrelation exp(-dt / T) = exp(-0.02).
  CHECK(lag_product / (n - 1) / var == doctest::Approx(std::exp(-0.02)).epsilon(2e-3));
}

TEST_CASE("wind gusts: each step's gust is the mean of its 1 ms OU sub-steps, over many steps") {
  // The reference: the OU recurrence on the 1 ms grid written out from the same draws (the
  // same seed's NormalRng), one step at a time, against what the set's steps see.
  for (const double dt : {1e-3, 2e-3, 5e-3}) {
    INFO("dt = " << dt);
    Wind wind;
    wind.mean = Vec3(1.5, -0.5, 0.0);
    wind.gust_intensity = 0.3;
    wind.seed = 21;
    const std::vector<Disturbance> list{wind};
    DisturbanceSet set(list, VehicleParams{}, dt);
    DisturbanceSet::Boxes boxes{};
    set.reset(Vec3::Zero(), boxes);
    const int substeps = static_cast<int>(std::lround(dt / 1e-3));
    const double decay = std::exp(-(dt / substeps) / (wind.length_scale / wind.mean.norm()));
    const double innovation = wind.gust_intensity * std::sqrt(1.0 - decay * decay);
    NormalRng rng(wind.seed);
    Vec3 g;
    for (int a = 0; a < 3; ++a) g[a] = wind.gust_intensity * rng.normal();
    double worst = 0.0;
    for (int k = 0; k < 300; ++k) {  // several blocks of steps drawn ahead
      Vec3 sum = g;
      for (int j = 1; j < substeps; ++j) {
        for (int a = 0; a < 3; ++a) g[a] = decay * g[a] + innovation * rng.normal();
        sum += g;
      }
      const Vec3 expected = wind.mean + sum / substeps;
      worst = std::max(worst, (set.air_velocity(0) - expected).cwiseAbs().maxCoeff());
      set.begin_step(k * dt, Vec3::Zero(), Vec3::Zero(), boxes);
      set.end_step(boxes);
      for (int a = 0; a < 3; ++a) g[a] = decay * g[a] + innovation * rng.normal();
    }
    CHECK(worst < 1e-15);
  }
}

TEST_CASE("model mismatch: attitude bias is compensated by the integral loop, thrust scale too") {
  ModelMismatch mismatch;
  mismatch.attitude_bias = Vec3(0.03, -0.02, 0.0);
  // Within what the integrator can hold: |eta_z| <= 0.4 m s, ki_z = 1.5625: 0.62 m/s^2 of g.
  mismatch.thrust_scale = 0.99;
  mismatch.mass_scale = 1.03;
  SimulatorConfig config;
  config.controller_start = 1000.0;  // hover at p_d(0) all along
  Simulator sim(paper_circle(), controller_config(TimeSource::clock), config, {mismatch});
  const SimLog log = sim.run(100.0);  // the vertical integral mode is slow: ki / kp = 1 / 25 s
  REQUIRE_FALSE(log.crashed);
  const int last = log.size() - 1;
  // The attitude loop holds the *measured* roll at the command: the true roll is off by the bias.
  CHECK(log.rpy[3 * last] + 0.03 == doctest::Approx(log.roll_cmd[last]).epsilon(1e-3));
  CHECK((row3(log.p, last) - sim.controller().trajectory().state(0).head<3>()).norm() < 2e-3);
  CHECK(row3(log.v, last).norm() < 1e-3);
  // Actual thrust balances the true weight 1.03 m g; the command asks 1 / 0.99 more.
  CHECK(log.thrust[last] == doctest::Approx(1.03 * VehicleParams{}.hover_thrust()).epsilon(1e-3));
  CHECK(log.thrust_cmd[last] ==
        doctest::Approx(1.03 / 0.99 * VehicleParams{}.hover_thrust()).epsilon(2e-3));
}

// ------------------------------------------------------------------------------------------
// Crash, allocation, configuration

TEST_CASE("crash: without thrust it falls to the floor at sqrt(2 h / g), and the run stops") {
  ModelMismatch dead;
  dead.thrust_scale = 1e-12;
  SimulatorConfig config;
  Simulator sim(paper_circle(), controller_config(TimeSource::clock), config, {dead});
  const SimLog log = sim.run(5.0);
  CHECK(log.crashed);
  CHECK(log.crash_reason == CrashReason::floor);
  CHECK(std::string(to_string(log.crash_reason)) == "floor");
  const double expected = std::sqrt(2.0 * 1.0 / VehicleParams{}.gravity);
  CHECK(std::abs(log.crash_time - expected) <= 1e-3 + 1e-9);
  CHECK(log.crash_time >= expected);
  CHECK(log.t.back() == log.crash_time);
  CHECK(row3(log.p, log.size() - 1).z() > 0.0);
  CHECK(log.size() == static_cast<int>(std::lround(log.crash_time * 1000)) + 1);
  CHECK(sim.stopped());
  const RigidBodyState before = sim.state();
  CHECK_FALSE(sim.step());
  CHECK(sim.state().p == before.p);
  // And it runs on when asked not to stop.
  config.stop_on_crash = false;
  Simulator on(paper_circle(), controller_config(TimeSource::clock), config, {dead});
  const SimLog all = on.run(1.0);
  CHECK(all.crashed);
  CHECK(all.size() == 1000 + 1);
}

TEST_CASE("crash: tumbling past 90 degrees is a tilt crash") {
  Simulator sim(paper_circle(), controller_config(TimeSource::projection), SimulatorConfig{});
  RigidBodyState x = sim.state();
  x.omega = Vec3(60.0, 0.0, 0.0);  // more than the motors can stop within 90 degrees
  sim.reset(x);
  const SimLog log = sim.run(2.0);
  CHECK(log.crashed);
  CHECK(log.crash_reason == CrashReason::tilt);
  CHECK(log.crash_time > 0.0);
  CHECK(log.crash_time < 0.2);
  const int last = log.size() - 1;
  const Mat3 R = rotation_from_rpy(log.rpy[3 * last], log.rpy[3 * last + 1], log.rpy[3 * last + 2]);
  CHECK(R(2, 2) < 0.0);
  const Mat3 R_before =
      rotation_from_rpy(log.rpy[3 * last - 3], log.rpy[3 * last - 2], log.rpy[3 * last - 1]);
  CHECK(R_before(2, 2) >= 0.0);
}

TEST_CASE("the physics step and a logged run allocate nothing") {
  Hold hold;
  hold.start = 0.2;
  hold.end = 0.6;
  Payload payload;
  Wind wind;
  wind.gust_intensity = 0.3;
  ModelMismatch mismatch;
  mismatch.thrust_scale = 0.95;
  SimulatorConfig config;
  config.latency = 0.01;
  config.position_noise = 1e-3;
  config.velocity_noise = 1e-3;
  config.attitude_noise = 1e-3;
  config.motor_time_constant = 0.02;
  config.controller_start = 0.3;
  for (TimeSource source : {TimeSource::clock, TimeSource::projection}) {
    Simulator sim(paper_circle(), controller_config(source), config,
                  {hold, payload, wind, mismatch});
    SimLog log;
    log.resize(sim.log_capacity(2.0));
    sim.step();  // the first projection is global
    const long before = manreg_test::allocation_count();
    for (int k = 0; k < 500; ++k) sim.step();
    sim.run(1.0, log);
    CHECK(manreg_test::allocation_count() == before);
    CHECK(log.size() == 1000);
  }
}

TEST_CASE("bad configurations are rejected naming the field") {
  const auto traj = paper_circle();
  const auto cc = controller_config(TimeSource::clock);
  auto rejects = [&](const SimulatorConfig& c, const char* field) {
    CHECK_THROWS_WITH_AS(Simulator(traj, cc, c), doctest::Contains(field), std::invalid_argument);
  };
  SimulatorConfig c;
  c.attitude_rate = 300.0;  // 1000 / 300 is not an integer
  rejects(c, "attitude_rate");
  c = SimulatorConfig{};
  c.controller_rate = -1.0;
  rejects(c, "controller_rate");
  c = SimulatorConfig{};
  c.latency = 0.0105;
  rejects(c, "latency");
  c = SimulatorConfig{};
  c.log_decimation = 0;
  rejects(c, "log_decimation");
  c = SimulatorConfig{};
  c.max_tilt_crash = 4.0;
  rejects(c, "max_tilt_crash");
  c = SimulatorConfig{};
  c.attitude_gains.rate_kp[0] = 0.0;
  rejects(c, "rate_kp[0]");

  Hold bad_hold;
  bad_hold.end = -1.0;
  CHECK_THROWS_WITH_AS(Simulator(traj, cc, SimulatorConfig{}, {Wind{}, bad_hold}),
                       doctest::Contains("disturbances[1]: Hold.end"), std::invalid_argument);
  Hold stiff;
  stiff.stiffness = 1e6;
  CHECK_THROWS_WITH_AS(Simulator(traj, cc, SimulatorConfig{}, {stiff}),
                       doctest::Contains("stiffness"), std::invalid_argument);
  Wind bad_wind;
  bad_wind.length_scale = 0.0;
  CHECK_THROWS_WITH_AS(Simulator(traj, cc, SimulatorConfig{}, {bad_wind}),
                       doctest::Contains("length_scale"), std::invalid_argument);
  ModelMismatch bad_mismatch;
  bad_mismatch.thrust_scale = 0.0;
  CHECK_THROWS_WITH_AS(Simulator(traj, cc, SimulatorConfig{}, {bad_mismatch}),
                       doctest::Contains("thrust_scale"), std::invalid_argument);
  Simulator sim(traj, cc);
  CHECK_THROWS_AS(sim.run(-1.0), std::invalid_argument);
}

TEST_CASE("log decimation keeps every N-th sample of the same run") {
  SimulatorConfig config;
  Simulator full(paper_circle(), controller_config(TimeSource::projection), config);
  config.log_decimation = 5;
  Simulator sparse(paper_circle(), controller_config(TimeSource::projection), config);
  const SimLog a = full.run(1.0), b = sparse.run(1.0);
  REQUIRE(b.size() == 200);
  for (int k = 0; k < b.size(); ++k) {
    CHECK(b.t[k] == a.t[5 * k]);
    CHECK(row3(b.p, k) == row3(a.p, 5 * k));
  }
}

TEST_CASE(
    "path distance: the cursor's candidates give the full search's value on walks near, across and "
    "far from the path") {
  // A figure-eight polyline (it crosses itself at the origin), 5 mm apart like metrics.sample_path.
  std::vector<manreg::Vec3> vertices;
  const int m = 700;
  for (int i = 0; i < m; ++i) {
    const double s = 2.0 * manreg::kPi * i / (m - 1);
    vertices.emplace_back(0.5 * std::sin(s), 0.25 * std::sin(2.0 * s), -1.0 + 0.05 * std::cos(s));
  }
  const manreg::PathDistance path(vertices);
  auto brute_force = [&](const manreg::Vec3& q) {
    double best = std::numeric_limits<double>::infinity();
    for (int i = 0; i + 1 < m; ++i) {
      const manreg::Vec3 a = vertices[i], b = vertices[i + 1];
      const double s = std::clamp((q - a).dot(b - a) / (b - a).squaredNorm(), 0.0, 1.0);
      best = std::min(best, (q - (a + s * (b - a))).norm());
    }
    return best;
  };
  // Walks: along the path 1 cm off it, through the crossing, 0.5-2 m away (past the cursor's
  // candidate limit), and a jump.
  std::uint64_t state = 7;
  auto uniform = [&state] {
    state = state * 6364136223846793005ull + 1442695040888963407ull;
    return static_cast<double>(state >> 11) * 0x1.0p-53 - 0.5;
  };
  manreg::PathCursor cursor;
  int hint = 0, queries = 0;
  for (int walk = 0; walk < 4; ++walk) {
    const double offset = walk == 0 ? 0.01 : walk == 1 ? 0.002 : walk == 2 ? 0.8 : 0.03;
    for (int k = 0; k < 1500; ++k) {
      const double s =
          2.0 * manreg::kPi * (walk == 3 ? (k % 50) / 50.0 + 0.3 * (k / 50 % 2) : k / 1500.0);
      manreg::Vec3 q(0.5 * std::sin(s), 0.25 * std::sin(2.0 * s), -1.0 + 0.05 * std::cos(s));
      q += offset * manreg::Vec3(1.0 + uniform(), uniform(), 0.5 + uniform());
      const double got = path.distance(q, cursor);
      CHECK(got == path.distance(q, hint));  // the full search, bit for bit
      CHECK(got == doctest::Approx(brute_force(q)).epsilon(1e-12));
      ++queries;
    }
  }
  CHECK(queries == 6000);
}

TEST_CASE(
    "wind: at 500 Hz the gust path is the 1 kHz one, each step's gust the mean of the two 1 ms "
    "values") {
  Wind wind;
  wind.mean = Vec3(1.5, -0.5, 0.0);
  wind.gust_intensity = 0.3;
  wind.seed = 11;
  const VehicleParams vehicle;
  DisturbanceSet fine({wind}, vehicle, 1.0 / 1000.0), coarse({wind}, vehicle, 1.0 / 500.0);
  DisturbanceSet::Boxes boxes{};
  const Vec3 p(0.0, 0.0, -1.0);
  fine.reset(p, boxes);
  coarse.reset(p, boxes);
  for (int k = 0; k < 500; ++k) {
    const Vec3 first = fine.air_velocity(0) - wind.mean;  // the 1 kHz gust over [2k, 2k + 1] ms
    fine.end_step(boxes);
    const Vec3 second = fine.air_velocity(0) - wind.mean;
    fine.end_step(boxes);
    const Vec3 expected = wind.mean + (first + second) / 2.0;
    for (int a = 0; a < 3; ++a)
      CHECK(coarse.air_velocity(0)[a] == doctest::Approx(expected[a]).epsilon(1e-15));
    coarse.end_step(boxes);
  }
}

namespace {

// The hook's reference: an ordinary double Controller behind the OuterController interface,
// counting its calls.
class WrappedController final : public OuterController {
 public:
  explicit WrappedController(Controller controller) : controller_(std::move(controller)) {}
  void reset(double t) noexcept override {
    controller_.reset(t);
    ++resets;
    last_reset = t;
  }
  Status step(double t, const Vec7& z, ControlOutput& out) noexcept override {
    ++steps;
    return controller_.step(t, z, out);
  }
  int resets = 0, steps = 0;
  double last_reset = -1.0;

 private:
  Controller controller_;
};

}  // namespace

TEST_CASE("an outer controller wrapping the same Controller flies the simulator's own log") {
  // The hold-circle: hover 1 s, the hand from 0 to 6 s, the circle from 1 s, capped thrust.
  Hold hold;
  hold.start = 0.0;
  hold.end = 6.0;
  SimulatorConfig config;
  config.rotor_drag = false;
  config.controller_start = 1.0;
  const Trajectory circle = Trajectory::circle(Vec3(0, 0, -1), 0.25, 0.1);
  for (TimeSource source : {TimeSource::clock, TimeSource::projection}) {
    CAPTURE(static_cast<int>(source));
    ControllerConfig cc = controller_config(source, Gains());
    cc.max_thrust = 0.31;
    cc.disturbance_rejection = DisturbanceRejection::paper;
    Simulator own(circle, cc, config, {hold});
    const SimLog expected = own.run(8.0);

    Simulator hooked(circle, cc, config, {hold});
    WrappedController outer(Controller(circle, cc));
    hooked.set_outer_controller(&outer);
    hooked.reset();
    const SimLog log = hooked.run(8.0);
    CHECK(!log.crashed);
    CHECK(same_log(log, expected));
    CHECK(same_bits(log.p_ref, expected.p_ref));
    CHECK(same_bits(log.v_ref, expected.v_ref));
    CHECK(same_bits(log.pitch_cmd, expected.pitch_cmd));
    CHECK(same_bits(log.yaw_rate_cmd, expected.yaw_rate_cmd));
    CHECK(same_bits(log.lyapunov, expected.lyapunov));
    CHECK(same_bits(log.projection_status, expected.projection_status));
    // 7 s after the switch at 100 Hz: 700 control steps, the first at t = 1 s.
    CHECK(outer.steps == 700);
    CHECK(outer.resets == 2);  // reset() and the switch
    CHECK(outer.last_reset == 1.0);

    // It is the outer controller that flies: other gains, another log; nullptr: the own again.
    ControllerConfig other = cc;
    other.gains.kp *= 0.5;
    WrappedController softer(Controller(circle, other));
    hooked.set_outer_controller(&softer);
    hooked.reset();
    CHECK(!same_bits(hooked.run(8.0).p, expected.p));
    hooked.set_outer_controller(nullptr);
    hooked.reset();
    CHECK(same_log(hooked.run(8.0), expected));
  }
}

TEST_CASE(
    "RK4 of the free body: the AVX build gives the scalar build's numbers bit for bit, both "
    "the textbook RK4's") {
  VehicleParams vehicle;
  const sim_detail::RateConstants c(vehicle);
  std::uint64_t state = 12345;
  auto uniform = [&state] {  // in [-1, 1)
    state = state * 6364136223846793005ull + 1442695040888963407ull;
    return static_cast<double>(state >> 11) * 0x1.0p-52 - 1.0;
  };
  // The textbook RK4 of y = (p, v, q, omega) with its stage wrenches, q normalized after.
  using Vec13 = Eigen::Matrix<double, 13, 1>;
  auto derivative = [&](const Vec13& y, const Vec4& f, const Vec3& push, double drag) {
    const Vec3 v = y.segment<3>(3), w = y.segment<3>(10);
    const Eigen::Quaterniond q(y[6], y[7], y[8], y[9]);
    const Vec3 thrust = f[0] * (q.normalized().toRotationMatrix() * Vec3::UnitZ());
    const Eigen::Quaterniond dq = q * Eigen::Quaterniond(0.0, w[0], w[1], w[2]);
    const Vec3 Iw = vehicle.inertia.cwiseProduct(w);
    Vec13 k;
    k << v, vehicle.gravity * Vec3::UnitZ() + (push - drag * v - thrust) / vehicle.mass,
        0.5 * dq.w(), 0.5 * dq.x(), 0.5 * dq.y(), 0.5 * dq.z(),
        (f.tail<3>() - w.cross(Iw)).cwiseQuotient(vehicle.inertia);
    return k;
  };
  int compared = 0, avx = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    RigidBody::State x;
    x.p = Vec3(uniform(), uniform(), uniform() - 1.0);
    x.v = 3.0 * Vec3(uniform(), uniform(), uniform());
    x.q = Vec4(uniform(), uniform(), uniform(), uniform()).normalized();
    x.omega = (trial % 3 == 0 ? 30.0 : 3.0) * Vec3(uniform(), uniform(), uniform());
    const Vec3 push = trial % 2 ? Vec3(0.01 * uniform(), 0.01 * uniform(), 0.0) : Vec3::Zero();
    const double drag = trial % 2 ? 7.7e-3 : 0.0;
    Vec4 wrench[3];
    for (auto& w : wrench)
      w = Vec4(0.3 + 0.2 * uniform(), 1e-3 * uniform(), 1e-3 * uniform(), 1e-4 * uniform());
    if (trial % 4 == 0) wrench[1] = wrench[2] = wrench[0];  // no motor lag: one wrench
    const double h = trial % 5 == 0 ? 1e-3 : 2e-3;

    RigidBody::State scalar = x, vector = x;
    sim_detail::free_rk4_scalar(c, h, push, drag, wrench, scalar);
    if (sim_detail::free_rk4_avx(c, h, push, drag, wrench, vector)) {
      ++avx;
      // Bit patterns (the sign of a zero too), member by member (not the struct's padding).
      CHECK(std::memcmp(scalar.p.data(), vector.p.data(), sizeof(Vec3)) == 0);
      CHECK(std::memcmp(scalar.v.data(), vector.v.data(), sizeof(Vec3)) == 0);
      CHECK(std::memcmp(scalar.q.data(), vector.q.data(), sizeof(Vec4)) == 0);
      CHECK(std::memcmp(scalar.omega.data(), vector.omega.data(), sizeof(Vec3)) == 0);
    }

    Vec13 y;
    y << x.p, x.v, x.q, x.omega;
    const Vec13 k1 = derivative(y, wrench[0], push, drag);
    const Vec13 k2 = derivative(y + 0.5 * h * k1, wrench[1], push, drag);
    const Vec13 k3 = derivative(y + 0.5 * h * k2, wrench[1], push, drag);
    const Vec13 k4 = derivative(y + h * k3, wrench[2], push, drag);
    Vec13 ref = y + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    ref.segment<4>(6).normalize();
    Vec13 got;
    got << scalar.p, scalar.v, scalar.q, scalar.omega;
    CHECK((got - ref).cwiseAbs().maxCoeff() <= 1e-13 * (1.0 + ref.cwiseAbs().maxCoeff()));
    ++compared;
  }
  CHECK(compared == 2000);
  MESSAGE("AVX build compared on " << avx << " of 2000 steps (0: this CPU has no AVX)");
}
