#include "cases.hpp"

#include <cmath>
#include <cstring>
#include <limits>
#include <optional>

#include "figure8_table.h"  // generated: figure8, figure8_rows (Crazyswarm layout)
#include "manreg/controller.hpp"
#include "manreg/manreg.h"
#include "scripted_states.h"  // generated on the host by gen_states (the simulator)

namespace manreg_embedded {
namespace {

// Projection table samples, the same in float and double (so that their steps compare). The
// automatic 2000 does not fit the STM32F405: in double the table is 64 B a sample and
// construction needs as much again (it asks for ~290 KB).
constexpr int kTableSize = 128;

char* put_text(char* out, const char* text) {
  while (*text) *out++ = *text++;
  return out;
}

char* put_unsigned(char* out, unsigned long long x) {
  char digits[24];
  int n = 0;
  do {
    digits[n++] = static_cast<char>('0' + x % 10);
    x /= 10;
  } while (x);
  while (n) *out++ = digits[--n];
  return out;
}

char* put_hex(char* out, double x) {
  std::uint64_t bits;
  std::memcpy(&bits, &x, sizeof bits);
  *out++ = ' ';
  for (int shift = 60; shift >= 0; shift -= 4) *out++ = "0123456789abcdef"[(bits >> shift) & 0xF];
  return out;
}

void emit_step(const Hooks& hooks, const char* name, int k, double tau, const double command[4],
               std::uint32_t status) {
  char line[160];
  char* p = put_text(line, "step ");
  p = put_text(p, name);
  *p++ = ' ';
  p = put_unsigned(p, static_cast<unsigned>(k));
  p = put_hex(p, tau);
  for (int i = 0; i < 4; ++i) p = put_hex(p, command[i]);
  *p++ = ' ';
  p = put_unsigned(p, status);
  *p++ = '\n';
  *p = '\0';
  hooks.emit(line);
}

void emit_count(const Hooks& hooks, const char* name, int k, std::uint32_t count) {
  char line[64];
  char* p = put_text(line, "count ");
  p = put_text(p, name);
  *p++ = ' ';
  p = put_unsigned(p, static_cast<unsigned>(k));
  *p++ = ' ';
  p = put_unsigned(p, count);
  *p++ = '\n';
  *p = '\0';
  hooks.emit(line);
}

// The scripted rows [t, z(7)], then one non-finite state (the hover fallback).
template <typename Step>
void run_script(const Hooks& hooks, const char* name, const double (*rows)[8], int n, Step step) {
  for (int k = 0; k <= n; ++k) {
    double z[7];
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const double t = k < n ? rows[k][0] : rows[n - 1][0] + 0.01;
    for (int i = 0; i < 7; ++i) z[i] = k < n ? rows[k][1 + i] : (i == 0 ? nan : 0.0);
    double tau = 0.0, command[4];
    std::uint32_t count = 0;
    const std::uint32_t start = hooks.counter_start ? hooks.counter_start() : 0;
    const std::uint32_t status = step(t, z, tau, command);
    if (hooks.counter_stop) count = hooks.counter_stop(start);
    emit_step(hooks, name, k, tau, command, status);
    if (hooks.counter_stop) emit_count(hooks, name, k, count);
  }
}

}  // namespace

int run_cases(const Hooks& hooks) {
  {  // The circle through the C++ API: maneuver regulation, Crazyflie defaults.
    // The scripted states are double; a float build (manreg::Real) converts them here.
    using manreg::Real;
    const manreg::Trajectory circle = manreg::Trajectory::circle(
        Eigen::Vector3d(kCircleCenter[0], kCircleCenter[1], kCircleCenter[2]).cast<Real>(),
        static_cast<Real>(kCircleRadius), static_cast<Real>(kCircleSpeed));
    manreg::ControllerConfig config;
    config.time_source = manreg::TimeSource::projection;
    config.projector.table_size = kTableSize;
    manreg::ConfigError error;  // the non-throwing factory, as a flight stack would use it
    std::optional<manreg::Controller> made = manreg::Controller::create(circle, config, error);
    if (!made) {
      hooks.emit("error circle: ");
      hooks.emit(error.what());
      hooks.emit("\n");
      return 1;
    }
    manreg::Controller& controller = *made;
    manreg::ControlOutput out;
    // Armed on the first state (outside the timed steps): the first step is a warm one.
    controller.reset(
        static_cast<Real>(kCircleStates[0][0]),
        Eigen::Map<const Eigen::Matrix<double, 7, 1>>(&kCircleStates[0][1]).cast<Real>());
    if (hooks.after_setup) hooks.after_setup("circle");
    run_script(hooks, "circle", kCircleStates, kCircleSteps,
               [&](double t, const double* z, double& tau, double* command) {
                 const manreg::Vec7 zv =
                     Eigen::Map<const Eigen::Matrix<double, 7, 1>>(z).cast<Real>();
                 const auto status =
                     static_cast<std::uint32_t>(controller.step(static_cast<Real>(t), zv, out));
                 tau = out.tau;
                 command[0] = out.command.thrust;
                 command[1] = out.command.roll;
                 command[2] = out.command.pitch;
                 command[3] = out.command.yaw_rate;
                 return status;
               });
    if (hooks.after_steps) hooks.after_steps("circle");
  }
  {  // The figure8 through the C API, from the const Crazyswarm table.
    manreg_config config;
    manreg_config_init(&config);
    config.table_size = kTableSize;
    for (int i = 0; i < 3; ++i) config.offset_ned[i] = kFigure8Offset[i];
    manreg_controller* controller = nullptr;
    manreg_error error;
    if (manreg_controller_create(figure8, figure8_rows, &config, &controller, &error) !=
        MANREG_OK) {
      hooks.emit("error figure8: ");
      hooks.emit(error.message);
      hooks.emit("\n");
      return 1;
    }
    // Armed on the first state before the task starts (outside the timed steps): the first
    // step is a warm one.
    manreg_controller_arm(controller, kFigure8States[0][0], &kFigure8States[0][1]);
    if (hooks.after_setup) hooks.after_setup("figure8");
    manreg_output out;
    run_script(hooks, "figure8", kFigure8States, kFigure8Steps,
               [&](double t, const double* z, double& tau, double* command) {
                 const std::uint32_t status = manreg_controller_step(controller, t, z, &out);
                 tau = out.tau;
                 for (int i = 0; i < 4; ++i) command[i] = out.command[i];
                 return status;
               });
    if (hooks.after_steps) hooks.after_steps("figure8");
    manreg_controller_destroy(controller);
  }
  return 0;
}

}  // namespace manreg_embedded
