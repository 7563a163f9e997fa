// The simulator's configuration (SimulatorConfig), crash reasons, and the record of a run
// (SimLog, its CSV columns and file).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "manreg/simulator.hpp"
#include "require.hpp"

namespace manreg {

namespace {

using detail::require;

// True when x is an integer multiple of nothing but rounding: |x - round(x)| <= tol max(1, |x|).
bool near_integer(double x, double tol) {
  return std::abs(x - std::round(x)) <= tol * std::max(1.0, std::abs(x));
}

}  // namespace

const char* to_string(CrashReason reason) noexcept {
  switch (reason) {
    case CrashReason::none:
      return "";
    case CrashReason::floor:
      return "floor";
    case CrashReason::tilt:
      return "tilt";
    case CrashReason::non_finite:
      return "non_finite";
    case CrashReason::out_of_bounds:
      return "out_of_bounds";
  }
  return "";
}

void SimulatorConfig::validate() const {
  const std::string s = "SimulatorConfig.";
  require(std::isfinite(physics_rate) && physics_rate > 0.0, s + "physics_rate", physics_rate,
          "must be positive and finite");
  require(std::isfinite(attitude_rate) && attitude_rate > 0.0 && attitude_rate <= physics_rate &&
              near_integer(physics_rate / attitude_rate, 1e-9),
          s + "attitude_rate", attitude_rate,
          "must divide physics_rate (physics_rate / attitude_rate an integer)");
  require(std::isfinite(controller_rate) && controller_rate > 0.0 &&
              controller_rate <= physics_rate && near_integer(physics_rate / controller_rate, 1e-9),
          s + "controller_rate", controller_rate,
          "must divide physics_rate (physics_rate / controller_rate an integer)");
  require(std::isfinite(motor_time_constant) && motor_time_constant >= 0.0,
          s + "motor_time_constant", motor_time_constant, "must be finite and >= 0");
  require(std::isfinite(floor_altitude), s + "floor_altitude", floor_altitude, "must be finite");
  require(std::isfinite(max_tilt_crash) && max_tilt_crash > 0.0 && max_tilt_crash <= kPi,
          s + "max_tilt_crash", max_tilt_crash, "must be in (0, pi]");
  require(std::isfinite(max_distance) && max_distance > 0.0, s + "max_distance", max_distance,
          "must be positive and finite");
  require(std::isfinite(max_speed) && max_speed > 0.0, s + "max_speed", max_speed,
          "must be positive and finite");
  require(std::isfinite(position_noise) && position_noise >= 0.0, s + "position_noise",
          position_noise, "must be finite and >= 0");
  require(std::isfinite(velocity_noise) && velocity_noise >= 0.0, s + "velocity_noise",
          velocity_noise, "must be finite and >= 0");
  require(std::isfinite(attitude_noise) && attitude_noise >= 0.0, s + "attitude_noise",
          attitude_noise, "must be finite and >= 0");
  require(std::isfinite(latency) && latency >= 0.0 && latency <= 10.0 &&
              near_integer(latency * physics_rate, 1e-6),
          s + "latency", latency,
          "must be in [0, 10] s and a multiple of the physics step 1 / physics_rate");
  require(log_decimation >= 1, s + "log_decimation", log_decimation, "must be >= 1");
  require(std::isfinite(controller_start) && controller_start >= 0.0, s + "controller_start",
          controller_start, "must be finite and >= 0");
  try {
    attitude_gains.validate();
  } catch (const std::invalid_argument& e) {
    detail::fail(s, "attitude_gains: ", e.what());
  }
}

int SimulatorConfig::physics_per_attitude() const noexcept {
  return static_cast<int>(std::lround(physics_rate / attitude_rate));
}
int SimulatorConfig::physics_per_controller() const noexcept {
  return static_cast<int>(std::lround(physics_rate / controller_rate));
}
int SimulatorConfig::latency_steps() const noexcept {
  return static_cast<int>(std::lround(latency * physics_rate));
}

void SimLog::resize(int n) {
  const auto u = static_cast<std::size_t>(std::max(n, 0));
  for (auto* c : {&t, &tau, &yaw_ref, &thrust_cmd, &roll_cmd, &pitch_cmd, &yaw_rate_cmd, &thrust,
                  &lyapunov, &thread_tension})
    c->resize(u);
  for (auto* c : {&p, &v, &rpy, &omega, &p_ref, &v_ref, &disturbance_force, &payload_position})
    c->resize(3 * u);
  motor_forces.resize(4 * u);
  motor_saturated.resize(u);
  status.resize(u);
  projection_status.resize(u);
}

std::vector<std::string> SimLog::csv_columns() {
  std::vector<std::string> c{"t"};
  auto vec = [&c](const char* name, const char* const* suffix, int n) {
    for (int i = 0; i < n; ++i) c.push_back(std::string(name) + "_" + suffix[i]);
  };
  const char* xyz[] = {"x", "y", "z"};
  const char* motors[] = {"1", "2", "3", "4"};
  vec("p", xyz, 3);
  vec("v", xyz, 3);
  c.insert(c.end(), {"roll", "pitch", "yaw"});
  vec("omega", xyz, 3);
  c.push_back("tau");
  vec("p_ref", xyz, 3);
  vec("v_ref", xyz, 3);
  c.insert(c.end(), {"yaw_ref", "thrust_cmd", "roll_cmd", "pitch_cmd", "yaw_rate_cmd", "thrust"});
  vec("motor_force", motors, 4);
  c.insert(c.end(), {"motor_saturated", "status", "projection_status", "lyapunov"});
  vec("disturbance_force", xyz, 3);
  vec("payload_position", xyz, 3);
  c.push_back("thread_tension");
  return c;
}

void SimLog::write_csv(const std::string& path) const {
  std::ofstream f(path);
  if (!f) throw std::runtime_error("SimLog.write_csv: cannot open " + path);
  const auto columns = csv_columns();
  for (std::size_t i = 0; i < columns.size(); ++i) f << (i ? "," : "") << columns[i];
  f << '\n';
  char buf[32];
  auto num = [&](double x) {
    std::snprintf(buf, sizeof buf, "%.17g", x);
    f << ',' << buf;
  };
  for (std::size_t k = 0; k < t.size(); ++k) {
    std::snprintf(buf, sizeof buf, "%.17g", t[k]);
    f << buf;
    for (const auto* c : {&p, &v, &rpy, &omega})
      for (int i = 0; i < 3; ++i) num((*c)[3 * k + i]);
    num(tau[k]);
    for (const auto* c : {&p_ref, &v_ref})
      for (int i = 0; i < 3; ++i) num((*c)[3 * k + i]);
    for (const auto* c : {&yaw_ref, &thrust_cmd, &roll_cmd, &pitch_cmd, &yaw_rate_cmd, &thrust})
      num((*c)[k]);
    for (int i = 0; i < 4; ++i) num(motor_forces[4 * k + i]);
    f << ',' << static_cast<unsigned>(motor_saturated[k]) << ',' << status[k] << ','
      << static_cast<unsigned>(projection_status[k]);
    num(lyapunov[k]);
    for (const auto* c : {&disturbance_force, &payload_position})
      for (int i = 0; i < 3; ++i) num((*c)[3 * k + i]);
    num(thread_tension[k]);
    f << '\n';
  }
  if (!f) throw std::runtime_error("SimLog.write_csv: failed writing " + path);
}

}  // namespace manreg
