// Safe failure: no non-finite command, tau or cost with a success status, for any input
// and any configuration that validation accepts; trajectories that cannot be evaluated are
// refused; the simulator never calls a NaN state a flight.
#include <doctest/doctest.h>

#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "manreg/attitude_controller.hpp"
#include "manreg/controller.hpp"
#include "manreg/feedback_linearization.hpp"
#include "manreg/simulator.hpp"
#include "manreg/trajectory.hpp"

using namespace manreg;

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

bool finite(const AttitudeCommand& u) {
  return std::isfinite(u.thrust) && std::isfinite(u.roll) && std::isfinite(u.pitch) &&
         std::isfinite(u.yaw_rate);
}

// Every number of a ControlOutput, checked field by field (not through the guard's own test).
bool all_finite(const ControlOutput& o) {
  return finite(o.command) && std::isfinite(o.tau) && o.z_ref.allFinite() && o.mu.allFinite() &&
         o.mu_applied.allFinite() && o.integral.allFinite() && std::isfinite(o.lyapunov) &&
         std::isfinite(o.projection.tau) && std::isfinite(o.projection.cost);
}

bool is_safe_hover(const ControlOutput& o, double hover_thrust) {
  return o.command.thrust == hover_thrust && o.command.roll == 0.0 && o.command.pitch == 0.0 &&
         o.command.yaw_rate == 0.0;
}

// Number of random cases: MANREG_SAFETY_CASES overrides (a long run: 1000000).
int cases(int default_count) {
  if (const char* env = std::getenv("MANREG_SAFETY_CASES")) return std::max(1, std::atoi(env));
  return default_count;
}

VehicleParams no_idle_thrust() {
  VehicleParams v;
  v.motor_thrust_min = 0.0;
  return v;
}

}  // namespace

TEST_CASE("safety: feedback linearization with zero idle thrust and a free fall asked for") {
  const VehicleParams vehicle = no_idle_thrust();
  for (const Vec4& mu : {Vec4(0, 0, vehicle.gravity, 0), Vec4(0.3, -0.2, vehicle.gravity, 0.1),
                         Vec4(1.0, 2.0, 3.0 * vehicle.gravity, -0.4), Vec4(0, 0, 1e300, 0),
                         Vec4(1e300, -1e300, 1e300, 0)}) {
    CAPTURE(mu.transpose());
    AttitudeCommand u;
    Vec4 applied;
    const Status s = feedback_linearize(vehicle, 0.3, mu, u, &applied);
    CHECK(finite(u));
    CHECK(applied.allFinite());
    CHECK(has(s, Status::thrust_saturated_low));
    CHECK_FALSE(failed(s));
    // Zero thrust, level: the command achieves p'' = g e3 (free fall), as mu_applied says.
    CHECK(u.thrust == 0.0);
    CHECK(u.roll == 0.0);
    CHECK(u.pitch == 0.0);
    CHECK(u.yaw_rate == mu[3]);
    const Vec4 achieved = achieved_virtual_input(vehicle, 0.3, u);
    CHECK((achieved - applied).norm() < 1e-12);
  }
  // Just above the threshold: still the law (a tiny thrust, tilt within the limit).
  AttitudeCommand u;
  const Status s = feedback_linearize(vehicle, 0.0, Vec4(1.0, 0.0, vehicle.gravity - 1e-6, 0), u);
  CHECK(finite(u));
  CHECK(std::abs(u.pitch) <= vehicle.max_tilt + 1e-12);
  CHECK(has(s, Status::tilt_saturated));
}

TEST_CASE("safety: the controller with zero idle thrust above the path and descending") {
  ControllerConfig config;
  config.vehicle = no_idle_thrust();
  const Trajectory line = Trajectory::line(Vec3(0, 0, -1), Vec3(2, 0, -1), 0.5);
  for (TimeSource source : {TimeSource::projection, TimeSource::clock, TimeSource::time_stretch,
                            TimeSource::leash, TimeSource::update_law}) {
    config.time_source = source;
    Controller controller(line, config);
    ControlOutput out;
    // 26 cm above the path at rest (NED: z more negative is higher).
    Vec7 z;
    z << 0, 0, -1.26, 0, 0, 0, 0;
    Status s = controller.step(0.0, z, out);
    CHECK(all_finite(out));
    CHECK_FALSE(failed(s));
    // A 0.8 m/s descent from a hover over the start.
    controller.reset();
    z << 0, 0, -1.0, 0, 0, 0.8, 0;
    s = controller.step(0.0, z, out);
    CHECK(all_finite(out));
    CHECK_FALSE(failed(s));
    // Far above, falling fast: still a finite command.
    z << 0, 0, -50.0, 0, 0, -30.0, 0;
    s = controller.step(0.01, z, out);
    CHECK(all_finite(out));
  }
}

TEST_CASE("safety: absurd times give invalid_input and leave the controller usable") {
  const Trajectory circle = Trajectory::circle(Vec3(0, 0, -1), 0.5, 0.5);
  for (TimeSource source : {TimeSource::projection, TimeSource::clock, TimeSource::time_stretch,
                            TimeSource::leash, TimeSource::update_law}) {
    ControllerConfig config;
    config.time_source = source;
    Controller controller(circle, config);
    ControlOutput out;
    const Vec7 z = circle.state(0.0);
    controller.step(-1e308, z, out);
    CHECK(all_finite(out));
    const Status s = controller.step(1e308, z, out);  // 1e308 - (-1e308) overflows
    CHECK(has(s, Status::invalid_input));
    CHECK(all_finite(out));
    CHECK(is_safe_hover(out, config.vehicle.hover_thrust()));
    // No reset: the next valid steps are normal ones.
    controller.reset(0.0);
    Controller fresh(circle, config);
    ControlOutput a, b;
    Status sa = Status::ok, sb = Status::ok;
    for (int k = 0; k < 5; ++k) {
      sa = controller.step(0.01 * k, z, a);
      sb = fresh.step(0.01 * k, z, b);
    }
    CHECK_FALSE(failed(sa));
    CHECK(sa == sb);
    CHECK(a.tau == b.tau);
  }
  // The overflow without a reset: steps after it still succeed.
  ControllerConfig config;
  Controller controller(circle, config);
  ControlOutput out;
  const Vec7 z = circle.state(0.0);
  CHECK_FALSE(failed(controller.step(0.0, z, out)));
  controller.step(1e308, z, out);  // finite differences: a step, however odd
  CHECK(all_finite(out));
  CHECK(has(controller.step(-1e308, z, out), Status::invalid_input));  // -2e308 overflows
  CHECK(all_finite(out));
  const Status s = controller.step(0.01, z, out);
  CHECK_FALSE(failed(s));
  CHECK(all_finite(out));
}

TEST_CASE("safety: a state so large that the cost overflows is a failure, not a success") {
  const Trajectory circle = Trajectory::circle(Vec3(0, 0, -1), 0.5, 0.5);
  for (TimeSource source : {TimeSource::projection, TimeSource::clock, TimeSource::time_stretch,
                            TimeSource::leash, TimeSource::update_law}) {
    ControllerConfig config;
    config.time_source = source;
    Controller controller(circle, config);
    ControlOutput out;
    for (double scale : {1e154, 1e160, 1e200, 1e300, 1.7e308}) {
      CAPTURE(scale);
      Vec7 z;
      z << scale, -scale, scale, 0, 0, 0, 0;
      const Status s = controller.step(0.0, z, out);
      CHECK(all_finite(out));
      if (!std::isfinite(out.lyapunov) || !std::isfinite(out.projection.cost)) FAIL("non-finite");
      CHECK(failed(s));
      CHECK(is_safe_hover(out, config.vehicle.hover_thrust()));
    }
    // And it recovers at once.
    const Status s = controller.step(0.01, circle.state(0.0), out);
    CHECK_FALSE(failed(s));
    CHECK(out.lyapunov < 1e-3);
  }
}

TEST_CASE("safety: configuration validation refuses gains whose metric overflows") {
  ControllerConfig config;
  config.gains.kp = Vec3::Constant(1e300);
  config.gains.kd = Vec3::Constant(1e300);
  config.gains.ki = Vec3::Zero();
  CHECK_THROWS_WITH_AS(config.validate(), doctest::Contains("not finite"), std::invalid_argument);
  config.gains.kp = Vec3(1e-6, 1.0, 1.0);
  config.gains.kd = Vec3(1e8, 1.0, 1.0);
  try {
    config.validate();
    CHECK_NOTHROW(Controller(Trajectory::circle(Vec3(0, 0, -1), 0.5, 0.5), config));
  } catch (const std::invalid_argument& e) {
    CHECK(std::string(e.what()).find("ControllerConfig.gains") != std::string::npos);
  }
}

// The invariant over random configurations validation accepts and random, extreme inputs:
// every output is finite, and a step that could not compute one says so (failed()).
TEST_CASE("safety: property: random accepted configurations and extreme inputs never give NaN") {
  std::mt19937_64 engine(9009);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  auto log_uniform = [&](double lo, double hi) {
    return std::exp(std::log(lo) + unit(engine) * (std::log(hi) - std::log(lo)));
  };
  auto pick = [&](std::initializer_list<double> values) {
    return *(values.begin() + static_cast<std::ptrdiff_t>(engine() % values.size()));
  };
  const std::vector<Trajectory> trajectories = {
      Trajectory::circle(Vec3(0, 0, -1), 0.5, 1.0),
      Trajectory::line(Vec3(0, 0, -1), Vec3(1, 1, -2), 0.5, 0.3),
      Trajectory::lemniscate(Vec3(0, 0, -1), 1.0, 0.5, 6.0),
      Trajectory::turn(Vec3(0, 0, -1), 0.0, 1.2, 0.5, 2.0, 2.0, 0.3, 1.0),
  };
  const int n = cases(60);
  long steps = 0;
  int accepted = 0;
  for (int c = 0; c < n; ++c) {
    ControllerConfig config;
    config.vehicle.motor_thrust_min = pick({0.0, 0.0, 1e-300, 0.01, 0.07});
    config.vehicle.max_tilt = pick({1e-6, 0.3, 0.6, 1.5707963});
    const double kp = log_uniform(1e-6, 1e8), kd = log_uniform(1e-6, 1e8);
    config.gains.kp = Vec3(kp, log_uniform(1e-3, 1e3), kp);
    config.gains.kd = Vec3(kd, log_uniform(1e-3, 1e3), kd);
    if (engine() % 2) {
      config.gains.ki =
          Vec3::Constant(0.5 * std::min(kp * kd, config.gains.kp[1] * config.gains.kd[1]));
    } else {
      config.gains.ki = Vec3::Zero();
    }
    config.gains.kpsi = log_uniform(1e-6, 1e6);
    config.max_thrust = pick({0.0, config.vehicle.hover_thrust() * (1.0 + 1e-12), 0.3});
    constexpr TimeSource kSources[] = {TimeSource::clock, TimeSource::projection,
                                       TimeSource::time_stretch, TimeSource::leash,
                                       TimeSource::update_law};
    config.time_source = kSources[engine() % 5];
    config.max_rewind = pick({0.0, 1.0, kInf});
    config.rest_speed = pick({0.0, 0.02, 100.0});
    config.arrival_radius = pick({0.0, 0.05, 10.0});
    config.integral_limit = Vec3::Constant(pick({1e-12, 2.0, 1e12}));
    try {
      config.validate();
    } catch (const std::invalid_argument&) {
      continue;
    }
    ++accepted;
    // What validation accepts, the constructor builds.
    Controller controller(trajectories[static_cast<std::size_t>(c) % trajectories.size()], config);
    ControlOutput out;
    double t = pick({0.0, -1e9, 1e6});
    for (int k = 0; k < 40; ++k) {
      Vec7 z;
      const double scale = pick({0.0, 1e-3, 1.0, 30.0, 1e6, 1e150, 1e160, 1e300});
      for (int i = 0; i < 7; ++i) z[i] = scale * (2.0 * unit(engine) - 1.0);
      if (engine() % 20 == 0) z[static_cast<int>(engine() % 7)] = pick({kNaN, kInf, -kInf});
      const double u = unit(engine);
      if (u < 0.05) {
        t = pick({kNaN, kInf, -1e308, 1e308, -1e300});
      } else if (u < 0.1) {
        t -= 1.0;  // back in time
      } else if (!std::isfinite(t) || std::abs(t) > 1e12) {
        t = 0.0;
      } else {
        t += 0.01;
      }
      const Status s = controller.step(t, z, out);
      ++steps;
      CAPTURE(c);
      CAPTURE(k);
      CAPTURE(t);
      CAPTURE(z.transpose());
      REQUIRE(all_finite(out));
      if (failed(s)) REQUIRE(is_safe_hover(out, config.vehicle.hover_thrust()));
      if (!z.allFinite() || !std::isfinite(t)) REQUIRE(has(s, Status::invalid_input));
    }
  }
  MESSAGE("configurations accepted: " << accepted << " of " << n << ", steps: " << steps);
  CHECK(accepted > n / 4);
}

// ------------------------------------------------------------------------------------------
// Trajectories

TEST_CASE("safety: trajectories that cannot be evaluated are refused, naming the value") {
  // One piece, x = 1e308 t: a 1e308 coefficient.
  auto piece = [](double duration, double coefficient) {
    std::vector<double> c(Trajectory::kChannels * Trajectory::kCoefficients, 0.0);
    c[1] = coefficient;
    return Trajectory::piecewise_polynomial({duration}, c);
  };
  CHECK_NOTHROW(piece(1.0, 1.0));
  CHECK_THROWS_WITH_AS(piece(1.0, 1e308), doctest::Contains("1e+308"), std::invalid_argument);
  CHECK_THROWS_WITH_AS(piece(1e200, 1.0), doctest::Contains("1e+200"), std::invalid_argument);
  CHECK_THROWS_WITH_AS(piece(1e300, 0.0), doctest::Contains("1e+300"), std::invalid_argument);
  CHECK_THROWS_WITH_AS(piece(1e-9, 0.0), doctest::Contains("duration"), std::invalid_argument);
  // A high power on a long piece overflows where a short one does not.
  std::vector<double> c(Trajectory::kChannels * Trajectory::kCoefficients, 0.0);
  c[9] = 1.0;
  CHECK_NOTHROW(Trajectory::piecewise_polynomial({10.0}, c));
  CHECK_THROWS_WITH_AS(Trajectory::piecewise_polynomial({1e5}, c), doctest::Contains("channel x"),
                       std::invalid_argument);

  // Crazyswarm rows: 33 numbers, duration first.
  auto row = [](double duration, double coefficient) {
    std::ostringstream s;
    s << "duration,x^0,x^1,x^2,x^3,x^4,x^5,x^6,x^7,y^0,y^1,y^2,y^3,y^4,y^5,y^6,y^7,z^0,z^1,z^2,"
         "z^3,z^4,z^5,z^6,z^7,yaw^0,yaw^1,yaw^2,yaw^3,yaw^4,yaw^5,yaw^6,yaw^7\n";
    s << duration;
    for (int i = 0; i < 32; ++i) s << "," << (i == 1 ? coefficient : 0.0);
    s << "\n";
    return s.str();
  };
  CHECK_NOTHROW(Trajectory::from_crazyswarm_text(row(2.0, 0.5)));
  CHECK_THROWS_WITH_AS(Trajectory::from_crazyswarm_text(row(2.0, 1e308)),
                       doctest::Contains("<text>:2"), std::invalid_argument);
  CHECK_THROWS_WITH_AS(Trajectory::from_crazyswarm_text(row(1e300, 0.5)),
                       doctest::Contains("1e+300"), std::invalid_argument);

  // Analytic curves whose duration is 0 or inf, or whose derivatives overflow.
  const Vec3 o(0, 0, -1);
  CHECK_THROWS_WITH_AS(Trajectory::circle(o, 1.0, 1e308), doctest::Contains("duration"),
                       std::invalid_argument);
  CHECK_THROWS_WITH_AS(Trajectory::circle(o, 1e300, 1e-300), doctest::Contains("duration"),
                       std::invalid_argument);
  CHECK_THROWS_WITH_AS(Trajectory::circle(o, 1e-300, 1.0), doctest::Contains("circle"),
                       std::invalid_argument);
  CHECK_THROWS_WITH_AS(Trajectory::line(o, Vec3(1, 0, -1), 1e-320), doctest::Contains("duration"),
                       std::invalid_argument);
  CHECK_THROWS_WITH_AS(Trajectory::line(o, Vec3(1, 0, -1), 1e308), doctest::Contains("duration"),
                       std::invalid_argument);
  CHECK_THROWS_WITH_AS(Trajectory::line(o, Vec3(1e300, 0, -1), 1.0), doctest::Contains("line"),
                       std::invalid_argument);
  CHECK_THROWS_WITH_AS(Trajectory::lemniscate(o, 1.0, 1.0, 1e-9), doctest::Contains("lemniscate"),
                       std::invalid_argument);
  CHECK_THROWS_WITH_AS(Trajectory::circle(o, 1.0, 1.0, 1e300), doctest::Contains("yaw"),
                       std::invalid_argument);
}

TEST_CASE("safety: accepted random polynomials evaluate finite everywhere, up to snap") {
  std::mt19937_64 engine(77);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  int accepted = 0;
  for (int c = 0; c < 400; ++c) {
    const double duration = std::pow(10.0, 8.0 * unit(engine));
    std::vector<double> coefficients(Trajectory::kChannels * Trajectory::kCoefficients);
    for (double& x : coefficients) x = std::pow(10.0, 13.0 * unit(engine)) * unit(engine);
    try {
      const Trajectory t = Trajectory::piecewise_polynomial({duration}, coefficients);
      ++accepted;
      for (int i = -2; i <= 102; ++i) {
        FlatOutput f;
        t.evaluate(duration * i / 100.0, f);
        const bool ok = f.p.allFinite() && f.v.allFinite() && f.a.allFinite() && f.j.allFinite() &&
                        f.s.allFinite() && std::isfinite(f.yaw) && std::isfinite(f.yaw_rate) &&
                        std::isfinite(f.yaw_accel);
        REQUIRE(ok);
        REQUIRE(f.p.cwiseAbs().maxCoeff() <= Trajectory::kMaxMagnitude);
        REQUIRE(f.s.cwiseAbs().maxCoeff() <= Trajectory::kMaxMagnitude);
      }
    } catch (const std::invalid_argument&) {
    }
  }
  CHECK(accepted > 0);
}

TEST_CASE("safety: from_crazyswarm_csv refuses directories, FIFOs and devices at once") {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("manreg_safety_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  CHECK_THROWS_WITH_AS(Trajectory::from_crazyswarm_csv(dir.string()),
                       doctest::Contains("is a directory"), std::invalid_argument);
  const std::filesystem::path fifo = dir / "fifo.csv";
  REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);
  const auto start = std::chrono::steady_clock::now();
  CHECK_THROWS_WITH_AS(Trajectory::from_crazyswarm_csv(fifo.string()),
                       doctest::Contains("not a regular file"), std::invalid_argument);
  CHECK_THROWS_WITH_AS(Trajectory::from_crazyswarm_csv("/dev/zero"),
                       doctest::Contains("not a regular file"), std::invalid_argument);
  CHECK(std::chrono::steady_clock::now() - start < std::chrono::seconds(5));
  CHECK_THROWS_WITH_AS(Trajectory::from_crazyswarm_csv((dir / "missing.csv").string()),
                       doctest::Contains("cannot open"), std::invalid_argument);
  std::filesystem::remove_all(dir);
}

// ------------------------------------------------------------------------------------------
// Simulator

TEST_CASE("safety: absurd disturbances are refused at construction") {
  const Trajectory circle = Trajectory::circle(Vec3(0, 0, -1), 0.5, 0.5);
  const ControllerConfig cc;
  auto build = [&](const Disturbance& d) { return Simulator(circle, cc, SimulatorConfig{}, {d}); };
  CHECK_THROWS_WITH_AS(build(ModelMismatch{1.0, 1e300, Vec3::Zero()}),
                       doctest::Contains("thrust_scale"), std::invalid_argument);
  CHECK_THROWS_WITH_AS(build(ModelMismatch{1e-300, 1.0, Vec3::Zero()}),
                       doctest::Contains("mass_scale"), std::invalid_argument);
  Wind storm;
  storm.mean = Vec3(1e300, 0, 0);
  CHECK_THROWS_WITH_AS(build(storm), doctest::Contains("Wind.mean"), std::invalid_argument);
  Wind gusts;
  gusts.gust_intensity = 1e300;
  CHECK_THROWS_WITH_AS(build(gusts), doctest::Contains("gust_intensity"), std::invalid_argument);
  CHECK_NOTHROW(build(ModelMismatch{2.5, 0.5, Vec3::Zero()}));
  const ModelMismatch strong{1.0, 50.0, Vec3::Zero()};
  CHECK_THROWS_WITH_AS(Simulator(circle, cc, SimulatorConfig{}, {strong, strong}),
                       doctest::Contains("combined ModelMismatch.thrust_scale"),
                       std::invalid_argument);
  SimulatorConfig bad;
  bad.max_speed = kInf;
  CHECK_THROWS_WITH_AS(Simulator(circle, cc, bad), doctest::Contains("max_speed"),
                       std::invalid_argument);
}

TEST_CASE("safety: a run that leaves the stated bounds ends as a crash with the reason") {
  const Trajectory circle = Trajectory::circle(Vec3(0, 0, -1), 0.5, 0.5);
  SimulatorConfig config;
  config.max_speed = 50.0;
  Simulator sim(circle, ControllerConfig{}, config);
  RigidBodyState x;
  x.p = Vec3(0.5, 0, -1);
  x.v = Vec3(80.0, 0, 0);  // beyond max_speed at once
  sim.reset(x);
  const SimLog log = sim.run(1.0);
  CHECK(log.crashed);
  CHECK(log.crash_reason == CrashReason::out_of_bounds);
  CHECK(std::string(to_string(log.crash_reason)) == "out_of_bounds");
  CHECK(log.size() <= 3);

  SimulatorConfig far;
  far.max_distance = 2.0;
  Simulator sim2(circle, ControllerConfig{}, far);
  x.v = Vec3(30.0, 0, 0);
  sim2.reset(x);
  const SimLog log2 = sim2.run(1.0);
  CHECK(log2.crash_reason == CrashReason::out_of_bounds);
  CHECK(log2.crash_time < 0.2);
}

TEST_CASE("safety: the attitude loop flies a level hover for a NaN command and says so") {
  const VehicleParams vehicle;
  AttitudeController attitude(vehicle, AttitudeGains{}, 500.0);
  AttitudeController reference(vehicle, AttitudeGains{}, 500.0);
  AttitudeOutput out, expected;
  const Vec3 rpy(0.2, -0.1, 0.3), omega(0.5, -0.2, 0.1);
  for (const AttitudeCommand& bad :
       {AttitudeCommand{0.3, kNaN, 0.0, 0.0}, AttitudeCommand{kNaN, 0.0, 0.0, 0.0},
        AttitudeCommand{0.3, 0.0, 0.0, kInf}}) {
    attitude.step(rpy, omega, bad, out);
    reference.step(rpy, omega, AttitudeCommand{vehicle.hover_thrust(), 0.0, 0.0, 0.0}, expected);
    CHECK(out.command_fault);
    CHECK(out.valid);
    CHECK(out.torque.allFinite());
    CHECK(out.torque.norm() > 0.0);  // it levels the vehicle, not zero torque
    CHECK((out.torque - expected.torque).norm() == 0.0);
    CHECK(out.thrust == vehicle.hover_thrust());
  }
  attitude.step(rpy, omega, AttitudeCommand{0.3, 0.0, 0.0, 0.0}, out);
  CHECK_FALSE(out.command_fault);
}
