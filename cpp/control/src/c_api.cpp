// The C API (manreg.h) over manreg::Controller, through the non-throwing factories
// (Trajectory::try_from_crazyswarm_rows, Controller::create): a bad value is an error code
// with the message naming it, with or without exceptions. With exceptions, std::bad_alloc
// stops at this boundary too.
#include "manreg/manreg.h"

#include <cmath>
#include <cstring>
#include <new>
#include <optional>

#include "manreg/controller.hpp"
#include "require.hpp"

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

static_assert(MANREG_CRAZYSWARM_ROW == manreg::Trajectory::kCrazyswarmRow, "one row layout");

manreg_error_code report(manreg_error* error, manreg_error_code code, const char* message) {
  if (error) {
    error->code = code;
    manreg::detail::copy_text(error->message, sizeof error->message, message);  // truncates
  }
  return code;
}

manreg_error_code check_config(const manreg_config& config, manreg_error* error) {
  manreg::detail::Message m;
  if (config.time_source != MANREG_TIME_CLOCK && config.time_source != MANREG_TIME_PROJECTION) {
    m << "config.time_source = " << config.time_source << ": must be 0 or 1";
    return report(error, MANREG_ERROR_BAD_CONFIG, m.c_str());
  }
  for (int i = 0; i < 3; ++i)
    if (!std::isfinite(config.offset_ned[i])) {
      m << "config.offset_ned[" << i << "] = " << config.offset_ned[i] << ": must be finite";
      return report(error, MANREG_ERROR_BAD_CONFIG, m.c_str());
    }
  if (!(config.max_gap >= 0.0)) {
    m << "config.max_gap = " << config.max_gap << ": must be non-negative";
    return report(error, MANREG_ERROR_BAD_CONFIG, m.c_str());
  }
  return MANREG_OK;
}

manreg_error_code create(const double* rows, std::size_t row_count, const manreg_config& c,
                         manreg_controller** out, manreg_error* error) {
  manreg::ConfigError e;
  std::optional<manreg::Trajectory> trajectory = manreg::Trajectory::try_from_crazyswarm_rows(
      rows, row_count,
      Eigen::Vector3d(c.offset_ned[0], c.offset_ned[1], c.offset_ned[2]).cast<manreg::Real>(),
      static_cast<manreg::Real>(c.max_gap), e);
  if (!trajectory) return report(error, MANREG_ERROR_BAD_TRAJECTORY, e.what());
  manreg::ControllerConfig cc;
  cc.time_source = c.time_source == MANREG_TIME_CLOCK ? manreg::TimeSource::clock
                                                      : manreg::TimeSource::projection;
  for (int i = 0; i < 3; ++i) {
    cc.gains.kp[i] = static_cast<manreg::Real>(c.gains.kp[i]);
    cc.gains.kd[i] = static_cast<manreg::Real>(c.gains.kd[i]);
    cc.gains.ki[i] = static_cast<manreg::Real>(c.gains.ki[i]);
  }
  cc.gains.kpsi = static_cast<manreg::Real>(c.gains.kpsi);
  cc.projector.table_size = c.table_size;
  if (c.memory_budget > 0) {
    const manreg::MemoryPlan plan =
        manreg::ManeuverModel::plan_memory(*trajectory, cc, c.memory_budget);
    if (!plan.fits) {
      manreg::detail::Message m;
      m << "config.memory_budget = " << c.memory_budget << ": below the smallest tables ("
        << plan.use.total() << " B)";
      return report(error, MANREG_ERROR_BAD_CONFIG, m.c_str());
    }
    cc = plan.applied(cc);
  }
  std::optional<manreg::Controller> controller =
      manreg::Controller::create(std::move(*trajectory), cc, e);
  if (!controller) return report(error, MANREG_ERROR_BAD_CONFIG, e.what());
  *out = new (std::nothrow) manreg_controller{std::move(*controller), {}};
  if (!*out) return report(error, MANREG_ERROR_OUT_OF_MEMORY, "out of memory");
  return MANREG_OK;
}

// The C interface is double in every build; a float build converts at this boundary.
manreg::Vec7 state_of(const double z[7]) noexcept {
  return Eigen::Map<const Eigen::Matrix<double, 7, 1>>(z).cast<manreg::Real>();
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
  config->memory_budget = 0;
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
  if (!rows && row_count > 0)
    return report(error, MANREG_ERROR_NULL_ARGUMENT, "rows = NULL: no trajectory");
  manreg_config defaults;
  manreg_config_init(&defaults);
  const manreg_config& c = config ? *config : defaults;
  if (const manreg_error_code code = check_config(c, error)) return code;
#if defined(__cpp_exceptions)
  try {  // only std::bad_alloc can arrive: every bad value is an error value
    return create(rows, row_count, c, out, error);
  } catch (const std::bad_alloc&) {
    return report(error, MANREG_ERROR_OUT_OF_MEMORY, "out of memory");
  } catch (...) {
    return report(error, MANREG_ERROR_INTERNAL, "unknown exception");
  }
#else
  return create(rows, row_count, c, out, error);
#endif
}

void manreg_controller_destroy(manreg_controller* controller) { delete controller; }

void manreg_controller_reset(manreg_controller* controller, double t_start) {
  if (controller) controller->controller.reset(static_cast<manreg::Real>(t_start));
}

std::uint32_t manreg_controller_arm(manreg_controller* controller, double t_start,
                                    const double z[7]) {
  if (!controller) return MANREG_STATUS_INVALID_INPUT;
  if (!z) {
    controller->controller.reset(static_cast<manreg::Real>(t_start));
    return MANREG_STATUS_INVALID_INPUT;
  }
  const manreg::Vec7 state = state_of(z);
  return static_cast<std::uint32_t>(
      controller->controller.reset(static_cast<manreg::Real>(t_start), state));
}

std::uint32_t manreg_controller_step(manreg_controller* controller, double t, const double z[7],
                                     manreg_output* out) {
  if (!controller || !z || !out) return MANREG_STATUS_INVALID_INPUT;
  const manreg::Vec7 state = state_of(z);
  manreg::ControlOutput& o = controller->output;
  const std::uint32_t status = static_cast<std::uint32_t>(
      controller->controller.step(static_cast<manreg::Real>(t), state, o));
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
  const manreg::Vec7 z = controller->controller.trajectory().state(static_cast<manreg::Real>(tau));
  for (int i = 0; i < 7; ++i) z_ref[i] = z[i];
}

double manreg_controller_duration(const manreg_controller* controller) {
  return controller ? controller->controller.trajectory().duration() : 0.0;
}

}  // extern "C"
