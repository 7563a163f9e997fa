#include "manreg/controller_config.hpp"

#include <Eigen/Cholesky>
#include <cmath>
#include <string>

#include "require.hpp"

namespace manreg {

namespace {

using detail::reject;
using detail::require;

std::string field(const char* name) { return std::string("ControllerConfig.") + name; }

std::string field(const char* name, int axis) {
  return field(name) + "[" + std::to_string(axis) + "]";
}

bool finite_at_least(double x, double lo) { return std::isfinite(x) && x >= lo; }

}  // namespace

void ControllerConfig::validate() const {
  vehicle.validate();
  gains.validate();
  {
    // Gains that pass validate() can still be so extreme (1e300) that P overflows.
    const LyapunovMetric metric = lyapunov_metric(gains);
    if (!metric.P_full.allFinite() || !metric.P_z.allFinite() || !metric.W.allFinite() ||
        !metric.integral_shift.allFinite() || Eigen::LLT<Mat7>(metric.P_z).info() != Eigen::Success)
      detail::fail("ControllerConfig.gains: the Lyapunov metric P of kp = [", gains.kp.transpose(),
                   "], kd = [", gains.kd.transpose(), "], ki = [", gains.ki.transpose(),
                   "], kpsi = ", gains.kpsi,
                   " is not finite or not positive definite in floating point (gains too extreme)");
  }
  projector.validate();
  for (int i = 0; i < 3; ++i)
    require(std::isfinite(integral_limit[i]) && integral_limit[i] > 0.0, field("integral_limit", i),
            integral_limit[i], "must be positive and finite");
  if (!std::isfinite(max_thrust) || max_thrust < 0.0 ||
      (max_thrust > 0.0 && max_thrust <= vehicle.hover_thrust()))
    detail::fail("ControllerConfig.max_thrust = ", max_thrust,
                 ": must be 0 (the vehicle's limit) or above the hover thrust ",
                 vehicle.hover_thrust(), " N");
  require(finite_at_least(branch_hysteresis, 0.0), field("branch_hysteresis"), branch_hysteresis,
          "must be finite and >= 0");
  require(!std::isnan(max_rewind) && max_rewind >= 0.0, field("max_rewind"), max_rewind,
          "must be >= 0 (inf: no limit)");
  require(finite_at_least(arrival_radius, 0.0), field("arrival_radius"), arrival_radius,
          "must be finite and >= 0");
  require(
      std::isfinite(observer_bandwidth) && observer_bandwidth > 0.0 && observer_bandwidth <= 50.0,
      field("observer_bandwidth"), observer_bandwidth, "must be in (0, 50] rad/s");
  require(finite_at_least(along_path_limit, 0.0), field("along_path_limit"), along_path_limit,
          "must be finite and >= 0");
  for (int i = 0; i < 3; ++i)
    require(std::isfinite(feedforward_limit[i]) && feedforward_limit[i] > 0.0,
            field("feedforward_limit", i), feedforward_limit[i], "must be positive and finite");
  require(!std::isnan(integration_band) && integration_band > 0.0, field("integration_band"),
          integration_band, "must be > 0 (inf: no band)");
  switch (disturbance_rejection) {
    case DisturbanceRejection::paper:
    case DisturbanceRejection::conditional_integration:
    case DisturbanceRejection::split_integrator:
    case DisturbanceRejection::observer:
      break;
    default:
      reject(field("disturbance_rejection"), static_cast<int>(disturbance_rejection),
             "not a DisturbanceRejection");
  }
  require(finite_at_least(rest_speed, 0.0), field("rest_speed"), rest_speed,
          "must be finite and >= 0");
  require(finite_at_least(stretch_xy_error_max, 0.0), field("stretch_xy_error_max"),
          stretch_xy_error_max, "must be finite and >= 0");
  require(finite_at_least(stretch_z_error_max, 0.0), field("stretch_z_error_max"),
          stretch_z_error_max, "must be finite and >= 0");
  require(finite_at_least(leash_time, 0.0), field("leash_time"), leash_time,
          "must be finite and >= 0");
  require(finite_at_least(update_gain, 0.0), field("update_gain"), update_gain,
          "must be finite and >= 0");
  require(std::isfinite(update_rate_max) && update_rate_max > 0.0, field("update_rate_max"),
          update_rate_max, "must be finite and > 0");
  require(static_cast<unsigned>(time_source) <= static_cast<unsigned>(TimeSource::update_law),
          field("time_source"), static_cast<unsigned>(time_source), "not a TimeSource");
}

ReferenceTimeRules ControllerConfig::reference_time_rules() const noexcept {
  ReferenceTimeRules r;
  r.source = time_source;
  r.project_with_integral = project_with_integral;
  r.integral = gains.has_integral();
  r.rest_speed = rest_speed;
  r.branch_hysteresis = branch_hysteresis;
  r.max_rewind = max_rewind;
  r.arrival_radius = arrival_radius;
  r.stretch_xy_error_max = stretch_xy_error_max;
  r.stretch_z_error_max = stretch_z_error_max;
  r.leash_time = leash_time;
  r.update_gain = update_gain;
  r.update_rate_max = update_rate_max;
  return r;
}

}  // namespace manreg
