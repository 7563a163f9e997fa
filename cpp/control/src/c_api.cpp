// The C API (manreg.h) over manreg::Controller. Every exception stops at this boundary and
// becomes an error code with the message naming the bad value. Built with -fno-exceptions it
// has no handlers: the buffer and config checks here still report, a throw in the C++
// constructors cannot be compiled there.
#include "manreg/manreg.h"

#include <cmath>
#include <cstdio>
#include <cstring>
#include <new>
#include <stdexcept>
#include <vector>

#include "manreg/controller.hpp"

struct manreg_controller {
  manreg::Controller controller;
  manreg::ControlOutput output;  // workspace of step, reused
};

namespace {

static_assert(static_cast<std::uint32_t>(manreg::Status::arrived) == MANREG_STATUS_ARRIVED,
              "manreg.h status flags follow manreg::Status");
static_assert(static_cast<std::uint32_t>(manreg::Status::invalid_input) ==
                  MANREG_STATUS_INVALID_INPUT,
              "manreg.h status flags follow manreg::Status");

constexpr int kRow = MANREG_CRAZYSWARM_ROW;
constexpr int kC = manreg::Trajectory::kCoefficients;
constexpr int kCh = manreg::Trajectory::kChannels;

manreg_error_code report(manreg_error* error, manreg_error_code code, const char* message) {
  if (error) {
    error->code = code;
    std::snprintf(error->message, sizeof error->message, "%s", message);
  }
  return code;
}

// Crazyswarm rows (z-up) to the piecewise-polynomial layout of Trajectory (NED, padded to
// kCoefficients powers), as Trajectory::from_crazyswarm_csv converts a file.
manreg_error_code convert_rows(const double* rows, std::size_t row_count, const double offset[3],
                               double max_gap, std::vector<double>& durations,
                               std::vector<double>& coefficients, manreg_error* error) {
  char message[160];
  durations.resize(row_count);
  coefficients.assign(row_count * kCh * kC, 0.0);
  const double sign[kCh] = {1.0, -1.0, -1.0, -1.0};  // z-up to NED: x, -y, -z, -yaw
  for (std::size_t i = 0; i < row_count; ++i) {
    const double* row = rows + i * kRow;
    for (int k = 0; k < kRow; ++k)
      if (!std::isfinite(row[k])) {
        std::snprintf(message, sizeof message, "rows[%zu][%d] = %g: must be finite", i, k, row[k]);
        return report(error, MANREG_ERROR_BAD_TRAJECTORY, message);
      }
    if (!(row[0] > 0.0)) {
      std::snprintf(message, sizeof message, "rows[%zu][0] (duration) = %.17g: must be positive", i,
                    row[0]);
      return report(error, MANREG_ERROR_BAD_TRAJECTORY, message);
    }
    durations[i] = row[0];
    double* c = coefficients.data() + i * kCh * kC;
    for (int ch = 0; ch < kCh; ++ch)
      for (int k = 0; k < 8; ++k) c[ch * kC + k] = sign[ch] * row[1 + ch * 8 + k];
    for (int ch = 0; ch < 3; ++ch) c[ch * kC] += offset[ch];
  }
  for (std::size_t i = 0; i + 1 < row_count; ++i) {
    double gap2 = 0.0;
    for (int ch = 0; ch < 3; ++ch) {
      const double* c = coefficients.data() + i * kCh * kC + ch * kC;
      double end = 0.0;
      for (int k = kC - 1; k >= 0; --k) end = end * durations[i] + c[k];
      const double d = coefficients[(i + 1) * kCh * kC + ch * kC] - end;
      gap2 += d * d;
    }
    if (std::sqrt(gap2) > max_gap) {
      std::snprintf(message, sizeof message,
                    "rows[%zu] starts %.3g m from where rows[%zu] ends: above max_gap = %g m",
                    i + 1, std::sqrt(gap2), i, max_gap);
      return report(error, MANREG_ERROR_BAD_TRAJECTORY, message);
    }
  }
  return MANREG_OK;
}

manreg_error_code check_config(const manreg_config& config, manreg_error* error) {
  char message[160];
  if (config.time_source != MANREG_TIME_CLOCK && config.time_source != MANREG_TIME_PROJECTION) {
    std::snprintf(message, sizeof message, "config.time_source = %d: must be 0 or 1",
                  static_cast<int>(config.time_source));
    return report(error, MANREG_ERROR_BAD_CONFIG, message);
  }
  for (int i = 0; i < 3; ++i)
    if (!std::isfinite(config.offset_ned[i])) {
      std::snprintf(message, sizeof message, "config.offset_ned[%d] = %g: must be finite", i,
                    config.offset_ned[i]);
      return report(error, MANREG_ERROR_BAD_CONFIG, message);
    }
  if (!(config.max_gap >= 0.0)) {
    std::snprintf(message, sizeof message, "config.max_gap = %g: must be non-negative",
                  config.max_gap);
    return report(error, MANREG_ERROR_BAD_CONFIG, message);
  }
  return MANREG_OK;
}

}  // namespace

extern "C" {

void manreg_config_init(manreg_config* config) {
  if (!config) return;
  const manreg::Gains gains;
  config->time_source = MANREG_TIME_PROJECTION;
  for (int i = 0; i < 3; ++i) {
    config->gains.kp[i] = gains.kp[i];
    config->gains.kd[i] = gains.kd[i];
    config->gains.ki[i] = gains.ki[i];
    config->offset_ned[i] = 0.0;
  }
  config->gains.kpsi = gains.kpsi;
  config->table_size = 0;
  config->max_gap = 1e-3;
}

manreg_error_code manreg_controller_create(const double* rows, std::size_t row_count,
                                           const manreg_config* config, manreg_controller** out,
                                           manreg_error* error) {
  if (error) {
    error->code = MANREG_OK;
    error->message[0] = '\0';
  }
  if (!out) return report(error, MANREG_ERROR_NULL_ARGUMENT, "out = NULL: must point to a handle");
  *out = nullptr;
  if (row_count == 0) return report(error, MANREG_ERROR_BAD_TRAJECTORY, "row_count = 0: no pieces");
  if (!rows) return report(error, MANREG_ERROR_NULL_ARGUMENT, "rows = NULL: no trajectory");
  manreg_config defaults;
  manreg_config_init(&defaults);
  const manreg_config& c = config ? *config : defaults;
  if (const manreg_error_code code = check_config(c, error)) return code;
#if defined(__cpp_exceptions)
  try {
#endif
    std::vector<double> durations, coefficients;
    if (const manreg_error_code code =
            convert_rows(rows, row_count, c.offset_ned, c.max_gap, durations, coefficients, error))
      return code;
    manreg::Trajectory trajectory =
        manreg::Trajectory::piecewise_polynomial(durations, coefficients, false);
    manreg::ControllerConfig cc;
    cc.time_source = c.time_source == MANREG_TIME_CLOCK ? manreg::TimeSource::clock
                                                        : manreg::TimeSource::projection;
    for (int i = 0; i < 3; ++i) {
      cc.gains.kp[i] = c.gains.kp[i];
      cc.gains.kd[i] = c.gains.kd[i];
      cc.gains.ki[i] = c.gains.ki[i];
    }
    cc.gains.kpsi = c.gains.kpsi;
    cc.projector.table_size = c.table_size;
    *out = new manreg_controller{manreg::Controller(std::move(trajectory), cc), {}};
    return MANREG_OK;
#if defined(__cpp_exceptions)
  } catch (const std::bad_alloc&) {
    return report(error, MANREG_ERROR_OUT_OF_MEMORY, "out of memory");
  } catch (const std::invalid_argument& e) {
    return report(error, MANREG_ERROR_BAD_CONFIG, e.what());
  } catch (const std::exception& e) {
    return report(error, MANREG_ERROR_INTERNAL, e.what());
  } catch (...) {
    return report(error, MANREG_ERROR_INTERNAL, "unknown exception");
  }
#endif
}

void manreg_controller_destroy(manreg_controller* controller) { delete controller; }

void manreg_controller_reset(manreg_controller* controller, double t_start) {
  if (controller) controller->controller.reset(t_start);
}

std::uint32_t manreg_controller_step(manreg_controller* controller, double t, const double z[7],
                                     manreg_output* out) {
  if (!controller || !z || !out) return MANREG_STATUS_INVALID_INPUT;
  const manreg::Vec7 state = Eigen::Map<const manreg::Vec7>(z);
  manreg::ControlOutput& o = controller->output;
  const std::uint32_t status = static_cast<std::uint32_t>(controller->controller.step(t, state, o));
  out->command[MANREG_THRUST] = o.command.thrust;
  out->command[MANREG_ROLL] = o.command.roll;
  out->command[MANREG_PITCH] = o.command.pitch;
  out->command[MANREG_YAW_RATE] = o.command.yaw_rate;
  out->tau = o.tau;
  for (int i = 0; i < 7; ++i) out->z_ref[i] = o.z_ref[i];
  out->lyapunov = o.lyapunov;
  out->status = status;
  return status;
}

void manreg_controller_reference(const manreg_controller* controller, double tau, double z_ref[7]) {
  if (!controller || !z_ref) return;
  const manreg::Vec7 z = controller->controller.trajectory().state(tau);
  for (int i = 0; i < 7; ++i) z_ref[i] = z[i];
}

double manreg_controller_duration(const manreg_controller* controller) {
  return controller ? controller->controller.trajectory().duration() : 0.0;
}

}  // extern "C"
