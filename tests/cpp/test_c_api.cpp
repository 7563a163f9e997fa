// The C API (manreg.h): the same controller as the C++ API, the Crazyswarm buffer read as the
// CSV is, and errors that name the bad value instead of exceptions.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "manreg/controller.hpp"
#include "manreg/manreg.h"
#include "test_support.hpp"

using namespace manreg;

namespace {

const std::string kFigure8 =
    "/crazyswarm2__crazyflie_examples__crazyflie_examples__data__figure8.csv";

struct CController {
  manreg_controller* handle = nullptr;
  ~CController() { manreg_controller_destroy(handle); }
};

manreg_error_code create(const std::vector<double>& rows, const manreg_config& config,
                         CController& c, manreg_error& error) {
  return manreg_controller_create(rows.data(), rows.size() / MANREG_CRAZYSWARM_ROW, &config,
                                  &c.handle, &error);
}

}  // namespace

TEST_CASE("C API: the same commands, tau and flags as the C++ controller on the figure8") {
  const std::string path = manreg_test::data_dir() + kFigure8;
  const std::vector<double> rows = manreg_test::read_crazyswarm_rows(path);
  const Vec3 offset(0.1, -0.2, -1.0);
  const Trajectory figure8 = Trajectory::from_crazyswarm_csv(path, offset);
  for (const bool pd : {false, true})
    for (const manreg_time_source source : {MANREG_TIME_CLOCK, MANREG_TIME_PROJECTION}) {
      CAPTURE(pd);
      CAPTURE(source);
      manreg_config config;
      manreg_config_init(&config);
      config.time_source = source;
      config.table_size = 300;
      for (int i = 0; i < 3; ++i) config.offset_ned[i] = offset[i];
      ControllerConfig cc;
      cc.time_source = source == MANREG_TIME_CLOCK ? TimeSource::clock : TimeSource::projection;
      cc.projector.table_size = 300;
      if (pd) {
        cc.gains = Gains::crazyflie_pd();
        cc.gains.kp = Vec3(9.0, 10.0, 30.0);
        for (int i = 0; i < 3; ++i) {
          config.gains.kp[i] = cc.gains.kp[i];
          config.gains.ki[i] = 0.0;
        }
      }
      CController c;
      manreg_error error;
      REQUIRE(create(rows, config, c, error) == MANREG_OK);
      CHECK(error.code == MANREG_OK);
      CHECK(manreg_controller_duration(c.handle) == figure8.duration());
      Controller reference(figure8, cc);
      ControlOutput expected;
      manreg_output out;
      const long before = manreg_test::allocation_count();
      for (int k = 0; k < 900; ++k) {  // past the end: arrival and rest
        const double t = 0.01 * k;
        Vec7 z = figure8.state(0.9 * t);  // lagging, and off the path
        z.head<3>() += Vec3(0.03 * std::sin(t), -0.02, 0.01 * std::cos(2 * t));
        z[zi::psi] += 0.05;
        const Status s = reference.step(t, z, expected);
        const std::uint32_t cs = manreg_controller_step(c.handle, t, z.data(), &out);
        REQUIRE(cs == static_cast<std::uint32_t>(s));
        CHECK(out.status == cs);
        CHECK(out.tau == expected.tau);
        CHECK(out.command[MANREG_THRUST] == expected.command.thrust);
        CHECK(out.command[MANREG_ROLL] == expected.command.roll);
        CHECK(out.command[MANREG_PITCH] == expected.command.pitch);
        CHECK(out.command[MANREG_YAW_RATE] == expected.command.yaw_rate);
        CHECK(out.lyapunov == expected.lyapunov);
        for (int i = 0; i < 7; ++i) CHECK(out.z_ref[i] == expected.z_ref[i]);
      }
      CHECK(manreg_test::allocation_count() == before);
      manreg_controller_reset(c.handle, 1.0);
      reference.reset(1.0);
      const Vec7 z = figure8.state(0.5);
      CHECK(manreg_controller_step(c.handle, 1.2, z.data(), &out) ==
            static_cast<std::uint32_t>(reference.step(1.2, z, expected)));
      CHECK(out.tau == expected.tau);
      // Armed: Controller::reset(t, z) behind it, the first step the same as the C++ one's.
      const Vec7 z0 = figure8.state(0.0) + Vec7::Constant(0.01);
      CHECK(manreg_controller_arm(c.handle, 2.0, z0.data()) ==
            static_cast<std::uint32_t>(reference.reset(2.0, z0)));
      CHECK(manreg_controller_step(c.handle, 2.0, z0.data(), &out) ==
            static_cast<std::uint32_t>(reference.step(2.0, z0, expected)));
      CHECK(out.tau == expected.tau);
      CHECK(out.command[MANREG_ROLL] == expected.command.roll);
      CHECK(manreg_controller_arm(nullptr, 0.0, z0.data()) == MANREG_STATUS_INVALID_INPUT);
      CHECK(manreg_controller_arm(c.handle, 0.0, nullptr) == MANREG_STATUS_INVALID_INPUT);
    }
}

TEST_CASE("C API: the buffer is z-up Crazyswarm rows, flown in NED with the offset") {
  const std::vector<double> rows =
      manreg_test::read_crazyswarm_rows(manreg_test::data_dir() + kFigure8);
  manreg_config config;
  manreg_config_init(&config);
  config.offset_ned[2] = -1.0;
  CController c;
  manreg_error error;
  REQUIRE(create(rows, config, c, error) == MANREG_OK);
  const std::size_t pieces = rows.size() / MANREG_CRAZYSWARM_ROW;
  double start = 0.0;
  for (std::size_t i = 0; i < pieces; ++i) {
    const double* row = rows.data() + i * MANREG_CRAZYSWARM_ROW;
    for (const double u : {0.0, 0.3, 0.8}) {
      const double s = u * row[0];
      double zup[4] = {0, 0, 0, 0}, dzup[4] = {0, 0, 0, 0};  // value and d/ds, power sums
      for (int ch = 0; ch < 4; ++ch)
        for (int k = 0; k < 8; ++k) {
          zup[ch] += row[1 + ch * 8 + k] * std::pow(s, k);
          if (k > 0) dzup[ch] += k * row[1 + ch * 8 + k] * std::pow(s, k - 1);
        }
      double z_ref[7];
      manreg_controller_reference(c.handle, start + s, z_ref);
      CHECK(z_ref[0] == doctest::Approx(zup[0]).epsilon(1e-12));
      CHECK(z_ref[1] == doctest::Approx(-zup[1]).epsilon(1e-12));
      CHECK(z_ref[2] == doctest::Approx(-zup[2] - 1.0).epsilon(1e-12));
      CHECK(z_ref[3] == doctest::Approx(dzup[0]).epsilon(1e-10).scale(1.0));
      CHECK(z_ref[4] == doctest::Approx(-dzup[1]).epsilon(1e-10).scale(1.0));
      CHECK(z_ref[5] == doctest::Approx(-dzup[2]).epsilon(1e-10).scale(1.0));
      CHECK(z_ref[6] == doctest::Approx(-zup[3]).epsilon(1e-12).scale(1.0));
    }
    start += row[0];
  }
  CHECK(manreg_controller_duration(c.handle) == doctest::Approx(start).epsilon(1e-14));
}

TEST_CASE("C API: bad buffers and configurations give an error code naming the value") {
  const std::vector<double> good =
      manreg_test::read_crazyswarm_rows(manreg_test::data_dir() + kFigure8);
  manreg_config config;
  manreg_config_init(&config);
  auto fails = [&](const std::vector<double>& rows, const manreg_config& cfg,
                   manreg_error_code code, const char* text) {
    CController c;
    c.handle = reinterpret_cast<manreg_controller*>(&c);  // must be overwritten with NULL
    manreg_error error;
    CHECK(create(rows, cfg, c, error) == code);
    CHECK(error.code == code);
    CHECK(c.handle == nullptr);
    CAPTURE(error.message);
    CHECK(std::strstr(error.message, text) != nullptr);
  };
  std::vector<double> rows = good;
  rows[1 * MANREG_CRAZYSWARM_ROW + 5] = std::numeric_limits<double>::quiet_NaN();
  fails(rows, config, MANREG_ERROR_BAD_TRAJECTORY, "rows[1][5] = nan");
  rows = good;
  rows[2 * MANREG_CRAZYSWARM_ROW] = -0.5;
  fails(rows, config, MANREG_ERROR_BAD_TRAJECTORY, "rows[2][0] (duration) = -0.5");
  rows = good;
  rows[3 * MANREG_CRAZYSWARM_ROW + 1] += 0.1;  // x^0 of piece 3: a 10 cm jump
  fails(rows, config, MANREG_ERROR_BAD_TRAJECTORY, "rows[3] starts 0.1 m from where rows[2]");
  fails(std::vector<double>(), config, MANREG_ERROR_BAD_TRAJECTORY, "row_count = 0");

  manreg_config bad = config;
  bad.gains.kp[1] = -2.0;
  fails(good, bad, MANREG_ERROR_BAD_CONFIG, "kp[1] = -2");
  bad = config;
  bad.gains.ki[0] = 100.0;  // above kp kd = 78: not Hurwitz
  fails(good, bad, MANREG_ERROR_BAD_CONFIG, "ki[0] = 100");
  bad = config;
  bad.time_source = 7;
  fails(good, bad, MANREG_ERROR_BAD_CONFIG, "config.time_source = 7");
  bad = config;
  bad.offset_ned[0] = std::numeric_limits<double>::infinity();
  fails(good, bad, MANREG_ERROR_BAD_CONFIG, "config.offset_ned[0] = inf");
  bad = config;
  bad.table_size = -3;
  fails(good, bad, MANREG_ERROR_BAD_CONFIG, "table_size = -3: must be 0 (auto) or in [8, ");
  bad = config;
  bad.max_gap = std::numeric_limits<double>::quiet_NaN();
  fails(good, bad, MANREG_ERROR_BAD_CONFIG, "config.max_gap = nan");

  manreg_controller* handle = nullptr;
  manreg_error error;
  CHECK(manreg_controller_create(nullptr, 3, &config, &handle, &error) ==
        MANREG_ERROR_NULL_ARGUMENT);
  CHECK(manreg_controller_create(good.data(), 10, &config, nullptr, nullptr) ==
        MANREG_ERROR_NULL_ARGUMENT);
  CHECK(manreg_controller_create(good.data(), 10, nullptr, &handle, nullptr) == MANREG_OK);
  manreg_controller_destroy(handle);
  manreg_controller_destroy(nullptr);
}

TEST_CASE("C API: a non-finite state gives a finite hover command and the invalid flag") {
  const std::vector<double> rows =
      manreg_test::read_crazyswarm_rows(manreg_test::data_dir() + kFigure8);
  CController c;
  REQUIRE(manreg_controller_create(rows.data(), rows.size() / MANREG_CRAZYSWARM_ROW, nullptr,
                                   &c.handle, nullptr) == MANREG_OK);
  double z[7] = {0, 0, 0, 0, 0, 0, 0};
  manreg_output out;
  CHECK((manreg_controller_step(c.handle, 0.0, z, &out) & MANREG_STATUS_INVALID_INPUT) == 0);
  z[4] = std::numeric_limits<double>::infinity();
  CHECK((manreg_controller_step(c.handle, 0.01, z, &out) & MANREG_STATUS_INVALID_INPUT) != 0);
  for (double u : out.command) CHECK(std::isfinite(u));
  CHECK(out.command[MANREG_THRUST] == doctest::Approx(VehicleParams{}.hover_thrust()));
  z[4] = 0.0;
  CHECK((manreg_controller_step(c.handle, std::nan(""), z, &out) & MANREG_STATUS_INVALID_INPUT) !=
        0);
  CHECK(manreg_controller_step(nullptr, 0.0, z, &out) == MANREG_STATUS_INVALID_INPUT);
}
