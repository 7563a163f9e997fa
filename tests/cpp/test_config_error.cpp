// Construction-time checks as values (the embedded path): each check() reports what the
// throwing validate() / constructor throws, with the same message; the non-throwing
// factories (Trajectory::try_*, ManeuverModel::create, Controller::create) build what the
// throwing ones build; the messages are formatted without streams as an ostream would.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <iomanip>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "manreg/aligned_allocator.hpp"
#include "manreg/controller.hpp"
#include "require.hpp"
#include "test_support.hpp"

using namespace manreg;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

// The message `f` throws, or "" when it does not throw.
template <class F>
std::string thrown(F&& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

// check() and validate() agree: both fine, or the same message.
template <class Config>
void agrees(const Config& c, const char* field_contains) {
  const ConfigError e = c.check();
  const std::string message = thrown([&] { c.validate(); });
  CHECK(e.ok() == message.empty());
  CHECK(std::string(e.what()) == message);
  if (!e.ok()) {
    CHECK(e.code == ErrorCode::invalid_argument);
    CHECK(std::string(e.field).find(field_contains) != std::string::npos);
  }
}

}  // namespace

TEST_CASE("Message formats numbers as an ostream does (%g), shortest and %.<n>g on request") {
  const double xs[] = {0.0,        -0.0,     1.0,       -2.0,   0.1,  1.0 / 3.0, 1e-300, 1e+200,
                       12345678.0, 123456.0, 1234567.0, 2.5e-5, kInf, -kInf,     kNaN,   5e-324};
  for (const double x : xs) {
    CAPTURE(x);
    std::ostringstream os;
    os << x << ' ' << std::setprecision(17) << x << ' ' << std::setprecision(3) << x;
    detail::Message m;
    m << x << ' ' << detail::Digits{x, 17} << ' ' << detail::Digits{x, 3};
    CHECK(std::string(m.c_str()) == os.str());
    detail::Message s;
    s << detail::Shortest{x};
    CHECK(std::string(s.c_str()) == detail::shortest(x));
    if (std::isfinite(x)) CHECK(std::strtod(s.c_str(), nullptr) == x);
  }
  detail::Message m;
  m << "n = " << 42 << ", i = " << std::size_t{7} << ", " << -3L;
  CHECK(std::string(m.c_str()) == "n = 42, i = 7, -3");
  const Eigen::RowVector3d v(1.0, -22.5, 3.0);
  std::ostringstream os;
  os << v;
  detail::Message e;
  e << v;
  CHECK(std::string(e.c_str()) == os.str());
}

TEST_CASE("Message truncates at its buffer, NUL-terminated") {
  detail::Message m;
  const std::string long_text(2 * ConfigError::kMessageSize, 'x');
  m << long_text << "tail";
  CHECK(std::string(m.c_str()) == long_text.substr(0, ConfigError::kMessageSize - 1));
}

TEST_CASE("check() reports what validate() throws, for every configuration") {
  agrees(VehicleParams{}, "");
  agrees(Gains{}, "");
  agrees(ProjectorOptions{}, "");
  agrees(ControllerConfig{}, "");
  {
    VehicleParams v;
    v.mass = -1.0;
    agrees(v, "VehicleParams.mass");
    v = VehicleParams{};
    v.inertia[1] = kNaN;
    agrees(v, "VehicleParams.inertia[1]");
    v = VehicleParams{};
    v.motor_thrust_max = 0.01;
    agrees(v, "VehicleParams.motor_thrust_max");
  }
  {
    Gains g;
    g.kp[1] = -2.0;
    agrees(g, "Gains.kp[1]");
    CHECK(std::string(g.check().what()) == "Gains.kp[1] = -2: must be positive (Hurwitz)");
    CHECK(g.check().value == -2.0);
    g = Gains{};
    g.ki[0] = 100.0;
    agrees(g, "Gains.ki[0]");
    g = Gains{};
    g.kpsi = kInf;
    agrees(g, "Gains.kpsi");
  }
  {
    ProjectorOptions o;
    o.table_size = -3;
    agrees(o, "ProjectorOptions.table_size");
    CHECK(std::string(o.check().what()) ==
          "ProjectorOptions.table_size = -3: must be 0 (auto) or in [8, 10000000]");
    o = ProjectorOptions{};
    o.hysteresis = 1.0;
    agrees(o, "ProjectorOptions.hysteresis");
  }
  {
    ControllerConfig c;
    c.gains.kd[2] = 0.0;
    agrees(c, "Gains.kd[2]");
    c = ControllerConfig{};
    c.gains = Gains::crazyflie_pd();
    c.gains.kp = Vec3(1e300, 1.0, 1.0);
    c.gains.kd = Vec3(1e-300, 1.0, 1.0);
    agrees(c, "ControllerConfig.gains");
    CHECK(std::string(c.check().what()).find("gains too extreme") != std::string::npos);
    c = ControllerConfig{};
    c.max_thrust = 0.1;
    agrees(c, "ControllerConfig.max_thrust");
    c = ControllerConfig{};
    c.feedforward_limit[2] = -1.0;
    agrees(c, "ControllerConfig.feedforward_limit[2]");
    c = ControllerConfig{};
    c.time_source = static_cast<TimeSource>(9);
    agrees(c, "ControllerConfig.time_source");
    c = ControllerConfig{};
    c.projector.max_iterations = 0;  // a nested check
    agrees(c, "ProjectorOptions.max_iterations");
  }
}

TEST_CASE("ControllerConfig::check: each field's rule, its message, and the first failure") {
  struct Case {
    void (*set)(ControllerConfig&);
    const char* message;  // "" when the value passes
  };
  const Case cases[] = {
      {[](ControllerConfig& c) { c.integral_limit[1] = 0.0; },
       "ControllerConfig.integral_limit[1] = 0: must be positive and finite"},
      {[](ControllerConfig& c) { c.integral_limit[2] = kInf; },
       "ControllerConfig.integral_limit[2] = inf: must be positive and finite"},
      {[](ControllerConfig& c) { c.branch_hysteresis = -1.0; },
       "ControllerConfig.branch_hysteresis = -1: must be finite and >= 0"},
      {[](ControllerConfig& c) { c.branch_hysteresis = 0.0; }, ""},
      {[](ControllerConfig& c) { c.max_rewind = kNaN; },
       "ControllerConfig.max_rewind = nan: must be >= 0 (inf: no limit)"},
      {[](ControllerConfig& c) { c.max_rewind = kInf; }, ""},
      {[](ControllerConfig& c) { c.arrival_radius = kInf; },
       "ControllerConfig.arrival_radius = inf: must be finite and >= 0"},
      {[](ControllerConfig& c) { c.observer_bandwidth = 50.5; },
       "ControllerConfig.observer_bandwidth = 50.5: must be in (0, 50] rad/s"},
      {[](ControllerConfig& c) { c.observer_bandwidth = 0.0; },
       "ControllerConfig.observer_bandwidth = 0: must be in (0, 50] rad/s"},
      {[](ControllerConfig& c) { c.observer_bandwidth = 50.0; }, ""},
      {[](ControllerConfig& c) { c.along_path_limit = -0.5; },
       "ControllerConfig.along_path_limit = -0.5: must be finite and >= 0"},
      {[](ControllerConfig& c) { c.feedforward_limit[0] = kNaN; },
       "ControllerConfig.feedforward_limit[0] = nan: must be positive and finite"},
      {[](ControllerConfig& c) { c.integration_band = 0.0; },
       "ControllerConfig.integration_band = 0: must be > 0 (inf: no band)"},
      {[](ControllerConfig& c) { c.integration_band = kInf; }, ""},
      {[](ControllerConfig& c) { c.disturbance_rejection = static_cast<DisturbanceRejection>(7); },
       "ControllerConfig.disturbance_rejection = 7: not a DisturbanceRejection"},
      {[](ControllerConfig& c) { c.rest_speed = -0.25; },
       "ControllerConfig.rest_speed = -0.25: must be finite and >= 0"},
      {[](ControllerConfig& c) { c.stretch_xy_error_max = kNaN; },
       "ControllerConfig.stretch_xy_error_max = nan: must be finite and >= 0"},
      {[](ControllerConfig& c) { c.stretch_z_error_max = -kInf; },
       "ControllerConfig.stretch_z_error_max = -inf: must be finite and >= 0"},
      {[](ControllerConfig& c) { c.leash_time = -2.0; },
       "ControllerConfig.leash_time = -2: must be finite and >= 0"},
      {[](ControllerConfig& c) { c.update_gain = kInf; },
       "ControllerConfig.update_gain = inf: must be finite and >= 0"},
      {[](ControllerConfig& c) { c.update_rate_max = 0.0; },
       "ControllerConfig.update_rate_max = 0: must be finite and > 0"},
      {[](ControllerConfig& c) { c.arc_length_samples = 1; },
       "ControllerConfig.arc_length_samples = 1: must be in [2, 10000000]"},
  };
  for (const Case& k : cases) {
    ControllerConfig c;
    k.set(c);
    CAPTURE(k.message);
    CHECK(std::string(c.check().what()) == k.message);
    agrees(c, "");
  }
  // Several bad fields: the first in check order is the one reported (the vehicle, the gains
  // and the projector's options first, then the fields in declaration order of the checks).
  ControllerConfig c;
  c.update_rate_max = -1.0;
  c.rest_speed = -1.0;
  c.integration_band = -1.0;
  c.max_thrust = -1.0;
  c.integral_limit[0] = -1.0;
  const char* order[] = {"integral_limit[0]", "max_thrust",      "integration_band",
                         "rest_speed",        "update_rate_max", ""};
  for (const char* field : order) {
    CAPTURE(field);
    const ConfigError e = c.check();
    CHECK(std::string(e.field) == (*field ? std::string("ControllerConfig.") + field : ""));
    if (std::string(field) == "integral_limit[0]") c.integral_limit[0] = 1.0;
    if (std::string(field) == "max_thrust") c.max_thrust = 0.0;
    if (std::string(field) == "integration_band") c.integration_band = 1.0;
    if (std::string(field) == "rest_speed") c.rest_speed = 0.0;
    if (std::string(field) == "update_rate_max") c.update_rate_max = 1.0;
  }
}

TEST_CASE(
    "the trajectory factories' argument errors name the factory, the argument and its value") {
  const Vec3 o = Vec3::Zero();
  CHECK(thrown([&] { Trajectory::circle(o, -1.0, 1.0); }) ==
        "Trajectory::circle: radius must be positive and finite, got -1");
  CHECK(thrown([&] { Trajectory::circle(Vec3(kNaN, 0.0, 2.5), 1.0, 1.0); }) ==
        "Trajectory::circle: center must be finite, got [nan, 0, 2.5]");
  CHECK(thrown([&] { Trajectory::circle(o, 1.0, 1.0, kInf); }) ==
        "Trajectory::circle: yaw must be finite, got inf");
  CHECK(thrown([&] { Trajectory::circle(o, 1.0, 1.0, 0.0, 0.0, -2); }) ==
        "Trajectory::circle: direction must be +1 or -1, got -2");
  CHECK(thrown([&] { Trajectory::line(Vec3(1.0, 2.0, 3.0), Vec3(1.0, 2.0, 3.0), 1.0); }) ==
        "Trajectory::line: end must differ from start (length 0)");
  CHECK(thrown([&] { Trajectory::hover(o, 0.0, -0.5); }) ==
        "Trajectory::hover: duration must be positive (inf: periodic), got -0.5");
  CHECK(thrown([&] { Trajectory::lemniscate(o, 1.0, 0.5, 0.0); }) ==
        "Trajectory::lemniscate: period must be positive and finite, got 0");
  CHECK(thrown([&] { Trajectory::turn(o, 0.0, 4.0, 1.0, 2.0, 2.0, 0.5, 1.0); }) ==
        "Trajectory::turn: turn_angle must satisfy 0 < |turn_angle| < pi, got 4");
  // ramp 0.5 * 1 m/s * 1 s = 0.5 m; cut 0.5 m * tan(pi/4)
  const std::string cut = detail::shortest(0.5 * std::tan(0.5 * (kPi / 2.0)));
  CHECK(thrown([&] { Trajectory::turn(o, 0.0, kPi / 2.0, 1.0, 0.25, 2.0, 0.5, 1.0); }) ==
        "Trajectory::turn: leg_in = 0.25 is shorter than the ramp (0.5) plus the corner cut (" +
            cut + ")");
  CHECK(thrown([&] { Trajectory::turn(o, 0.0, kPi / 2.0, 1.0, 2.0, 0.75, 0.5, 1.0); }) ==
        "Trajectory::turn: leg_out = 0.75 is shorter than the ramp (0.5) plus the corner cut (" +
            cut + ")");
}

TEST_CASE("try_piecewise_polynomial: the trajectory, or the error piecewise_polynomial throws") {
  const Trajectory circle = Trajectory::turn(Vec3(0, 0, -1), 0.0, 1.0, 1.0, 3.0, 3.0, 0.5, 1.0);
  const std::vector<double>& d = circle.piece_durations();
  const std::vector<double>& c = circle.piece_coefficients();
  ConfigError e;
  const std::optional<Trajectory> t = Trajectory::try_piecewise_polynomial(d, c, false, e);
  REQUIRE(t);
  CHECK(e.ok());
  for (double tau = -0.5; tau < circle.duration() + 0.5; tau += 0.173)
    CHECK(t->state(tau) == circle.state(tau));
  struct Bad {
    std::vector<double> durations, coefficients;
    bool periodic;
  };
  std::vector<double> nan_c = c, huge_c = c;
  nan_c[7] = kNaN;
  huge_c[3] = 1e30;
  std::vector<double> zero_d = d;
  zero_d[1] = 0.0;
  const Bad bads[] = {{{}, {}, false},
                      {zero_d, c, false},
                      {d, std::vector<double>(c.begin(), c.end() - 1), false},
                      {d, nan_c, false},
                      {d, huge_c, false},
                      {d, c, true}};  // does not close
  for (const Bad& b : bads) {
    const std::string message =
        thrown([&] { Trajectory::piecewise_polynomial(b.durations, b.coefficients, b.periodic); });
    REQUIRE(!message.empty());
    ConfigError be;
    CHECK(!Trajectory::try_piecewise_polynomial(b.durations, b.coefficients, b.periodic, be));
    CHECK(std::string(be.what()) == message);
    CHECK(message.rfind("Trajectory::piecewise_polynomial: ", 0) == 0);
  }
}

TEST_CASE("try_from_crazyswarm_rows reads a row buffer as from_crazyswarm_csv reads the file") {
  const std::string path =
      manreg_test::data_dir() +
      "/crazyswarm2__crazyflie_examples__crazyflie_examples__data__figure8.csv";
  std::vector<double> rows = manreg_test::read_crazyswarm_rows(path);
  const std::size_t n = rows.size() / Trajectory::kCrazyswarmRow;
  REQUIRE(n * Trajectory::kCrazyswarmRow == rows.size());
  const Vec3 offset(0.5, -0.25, -1.0);
  const Trajectory file = Trajectory::from_crazyswarm_csv(path, offset);
  ConfigError e;
  const std::optional<Trajectory> t =
      Trajectory::try_from_crazyswarm_rows(rows.data(), n, offset, 1e-3, e);
  REQUIRE(t);
  CHECK(e.ok());
  CHECK(t->piece_durations() == file.piece_durations());
  CHECK(t->piece_coefficients() == file.piece_coefficients());
  CHECK(Trajectory::from_crazyswarm_rows(rows.data(), n, offset).duration() == file.duration());

  auto fails = [&](const std::vector<double>& r, std::size_t count, const char* text) {
    const std::string text_s(text);
    CAPTURE(text_s);
    ConfigError be;
    CHECK(!Trajectory::try_from_crazyswarm_rows(r.data(), count, Vec3::Zero(), 1e-3, be));
    CHECK_MESSAGE(std::string(be.what()).find(text) != std::string::npos, std::string(be.what()));
    CHECK(thrown([&] { Trajectory::from_crazyswarm_rows(r.data(), count); }) == be.what());
  };
  std::vector<double> bad = rows;
  bad[1 * 33 + 5] = kNaN;
  fails(bad, n, "rows[1][5] = nan: must be finite");
  bad = rows;
  bad[2 * 33] = -0.5;
  fails(bad, n, "rows[2][0] (duration) = -0.5: must be positive");
  bad = rows;
  bad[3 * 33 + 1] += 0.1;
  fails(bad, n, "rows[3] starts 0.1 m from where rows[2] ends: above max_gap = 0.001 m");
  bad = rows;
  bad[(n - 1) * 33 + 8] = 1e30;  // x^7 of the last piece (no gap after it): beyond the bound
  const std::string last = "Trajectory::piecewise_polynomial: piece " + std::to_string(n - 1) +
                           ", channel x: its fourth derivative can reach";
  fails(bad, n, last.c_str());
  fails(rows, 0, "row_count = 0: no pieces");
  ConfigError ne;
  CHECK(!Trajectory::try_from_crazyswarm_rows(nullptr, 3, Vec3::Zero(), 1e-3, ne));
  CHECK(ne.code == ErrorCode::null_argument);
  CHECK(!Trajectory::try_from_crazyswarm_rows(rows.data(), n, Vec3(0, kInf, 0), 1e-3, ne));
  CHECK(std::string(ne.what()) == "offset_ned[1] = inf: must be finite");
  CHECK(!Trajectory::try_from_crazyswarm_rows(rows.data(), n, Vec3::Zero(), kNaN, ne));
  CHECK(std::string(ne.what()) == "max_gap = nan: must be non-negative");
}

TEST_CASE("Controller::create: the controller the constructor builds, or the error it throws") {
  const Trajectory circle = Trajectory::circle(Vec3(0, 0, -1), 0.5, 0.5);
  ControllerConfig config;
  config.projector.table_size = 200;
  ConfigError e;
  std::optional<Controller> made = Controller::create(circle, config, e);
  REQUIRE(made);
  CHECK(e.ok());
  Controller reference(circle, config);
  ControlOutput a, b;
  for (int k = 0; k < 50; ++k) {
    const double t = 0.01 * k;
    Vec7 z = circle.state(t);
    z.head<3>() += Vec3(0.04, -0.02, 0.01);
    CHECK(made->step(t, z, a) == reference.step(t, z, b));
    CHECK(a.command.thrust == b.command.thrust);
    CHECK(a.command.roll == b.command.roll);
    CHECK(a.tau == b.tau);
  }

  ControllerConfig bad = config;
  bad.gains.kp[1] = -2.0;
  CHECK(!Controller::create(circle, bad, e));
  CHECK(std::string(e.what()) == "Gains.kp[1] = -2: must be positive (Hurwitz)");
  CHECK(std::string(e.field) == "Gains.kp[1]");
  CHECK(e.value == -2.0);
  CHECK(thrown([&] { Controller(circle, bad); }) == e.what());
  CHECK(!ManeuverModel::create(circle, bad, e));
  CHECK(ManeuverModel::check(circle, config).ok());

  CHECK(!Controller::create(std::shared_ptr<const ManeuverModel>(), e));
  CHECK(e.code == ErrorCode::null_argument);
  CHECK(thrown([&] { Controller(std::shared_ptr<const ManeuverModel>()); }) == e.what());
}

TEST_CASE("Projector::check: what the constructor refuses, as a value") {
  const Trajectory line = Trajectory::line(Vec3(0, 0, -1), Vec3(2, 0, -1), 1.0);
  const Mat7 good = lyapunov_metric(Gains::crazyflie_pd()).P_z;
  CHECK(Projector::check(line, good, {}).ok());
  Mat7 asymmetric = good;
  asymmetric(0, 3) += 0.5;
  Mat7 indefinite = good;
  indefinite(2, 2) = -1.0;
  Mat7 nan = good;
  nan(4, 4) = kNaN;
  ProjectorOptions options;
  options.table_size = 3;
  for (const Mat7& P : {asymmetric, indefinite, nan}) {
    const ConfigError e = Projector::check(line, P, {});
    CHECK(!e.ok());
    CHECK(thrown([&] { Projector(line, P); }) == e.what());
  }
  const ConfigError e = Projector::check(line, good, options);
  CHECK(std::string(e.what()).rfind("ProjectorOptions.table_size = 3", 0) == 0);
  CHECK(thrown([&] { Projector(line, good, options); }) == e.what());
}

TEST_CASE("AlignedAllocator: 16-byte aligned blocks through the counted operator new") {
  std::vector<std::vector<double, AlignedAllocator<double, 16>>> blocks;
  const long before = manreg_test::allocation_count();
  for (int n = 1; n <= 64; ++n) {
    blocks.emplace_back(static_cast<std::size_t>(n), double(n));
    CHECK(reinterpret_cast<std::uintptr_t>(blocks.back().data()) % 16 == 0);
  }
  CHECK(manreg_test::allocation_count() - before >= 64);  // one counted block each
  for (int n = 1; n <= 64; ++n)
    for (double x : blocks[static_cast<std::size_t>(n - 1)]) CHECK(x == double(n));
}

TEST_CASE("compact_number (the embedded image's formatter) prints %g as printf does") {
  auto compact = [](double x, int p) {
    char b[32];
    return std::string(b, detail::compact_number(b, x, p));
  };
  auto printf_g = [](double x, int p) {
    char b[64];
    std::snprintf(b, sizeof b, "%.*g", p, x);
    return std::string(b);
  };
  const double xs[] = {0.0,
                       -0.0,
                       1.0,
                       -2.0,
                       0.1,
                       1.0 / 3.0,
                       1e-300,
                       1e+200,
                       12345678.0,
                       123456.0,
                       999999.4,
                       9.9999996,
                       2.5e-5,
                       1e-5,
                       1e-4,
                       100.0,
                       -0.001,
                       5e-324,
                       1.7976931348623157e308,
                       39.0625,
                       1e7};
  for (const double x : xs)
    for (const int p : {1, 3, 6, 10}) {
      CAPTURE(x);
      CAPTURE(p);
      CHECK(compact(x, p) == printf_g(x, p));
    }
  CHECK(compact(kNaN, 6) == "nan");
  CHECK(compact(-kInf, 6) == "-inf");
  CHECK(compact(0.1, 0) == "0.1");  // shortest: 15 digits
  // Random values (a value on a rounding tie can round the other way: the scaling rounds).
  for (int i = 0; i < 2000; ++i) {
    const double x = std::pow(10.0, manreg_test::uniform(-30, 30)) * manreg_test::uniform(-1, 1);
    const std::string c = compact(x, 6);
    CAPTURE(x);
    CHECK(std::abs(std::strtod(c.c_str(), nullptr) - x) <= 5e-6 * std::abs(x));
  }
}
