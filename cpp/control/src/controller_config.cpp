#include "manreg/controller_config.hpp"

#include <cmath>

#include "manreg/real.hpp"
#include "require.hpp"

namespace manreg {
inline namespace MANREG_ABI {

namespace {

bool finite_at_least(Real x, Real lo) { return std::isfinite(x) && x >= lo; }

}  // namespace

void ControllerConfig::validate() const { detail::raise_if(check()); }

ConfigError ControllerConfig::check() const noexcept {
  detail::Checker c("ControllerConfig.");
  c.add(vehicle.check());
  c.add(metric_error(gains));  // gains.check(), then P
  c.add(projector.check());
  for (int i = 0; i < 3; ++i)
    c.require(std::isfinite(integral_limit[i]) && integral_limit[i] > 0.0, "integral_limit", i,
              integral_limit[i], "must be positive and finite");
  {
    detail::Message m;
    m << "ControllerConfig.max_thrust = " << max_thrust
      << ": must be 0 (the vehicle's limit) or above the hover thrust " << vehicle.hover_thrust()
      << " N";
    c.require_text(std::isfinite(max_thrust) && max_thrust >= 0.0 &&
                       !(max_thrust > 0.0 && max_thrust <= vehicle.hover_thrust()),
                   "max_thrust", max_thrust, m);
  }
  c.require(finite_at_least(branch_hysteresis, 0.0), "branch_hysteresis", branch_hysteresis,
            "must be finite and >= 0");
  c.require(!std::isnan(max_rewind) && max_rewind >= 0.0, "max_rewind", max_rewind,
            "must be >= 0 (inf: no limit)");
  c.require(finite_at_least(arrival_radius, 0.0), "arrival_radius", arrival_radius,
            "must be finite and >= 0");
  c.require(
      std::isfinite(observer_bandwidth) && observer_bandwidth > 0.0 && observer_bandwidth <= 50.0,
      "observer_bandwidth", observer_bandwidth, "must be in (0, 50] rad/s");
  c.require(finite_at_least(along_path_limit, 0.0), "along_path_limit", along_path_limit,
            "must be finite and >= 0");
  for (int i = 0; i < 3; ++i)
    c.require(std::isfinite(feedforward_limit[i]) && feedforward_limit[i] > 0.0,
              "feedforward_limit", i, feedforward_limit[i], "must be positive and finite");
  c.require(!std::isnan(integration_band) && integration_band > 0.0, "integration_band",
            integration_band, "must be > 0 (inf: no band)");
  bool known_rejection = false;
  switch (disturbance_rejection) {
    case DisturbanceRejection::paper:
    case DisturbanceRejection::conditional_integration:
    case DisturbanceRejection::split_integrator:
    case DisturbanceRejection::observer:
      known_rejection = true;
      break;
  }
  c.require(known_rejection, "disturbance_rejection", static_cast<int>(disturbance_rejection),
            "not a DisturbanceRejection");
  c.require(finite_at_least(rest_speed, 0.0), "rest_speed", rest_speed, "must be finite and >= 0");
  c.require(finite_at_least(stretch_xy_error_max, 0.0), "stretch_xy_error_max",
            stretch_xy_error_max, "must be finite and >= 0");
  c.require(finite_at_least(stretch_z_error_max, 0.0), "stretch_z_error_max", stretch_z_error_max,
            "must be finite and >= 0");
  c.require(finite_at_least(leash_time, 0.0), "leash_time", leash_time, "must be finite and >= 0");
  c.require(finite_at_least(update_gain, 0.0), "update_gain", update_gain,
            "must be finite and >= 0");
  c.require(std::isfinite(update_rate_max) && update_rate_max > 0.0, "update_rate_max",
            update_rate_max, "must be finite and > 0");
  c.require(arc_length_samples >= 2 && arc_length_samples <= 10'000'000, "arc_length_samples",
            arc_length_samples, "must be in [2, 10000000]");
  c.require(static_cast<unsigned>(time_source) <= static_cast<unsigned>(TimeSource::update_law),
            "time_source", static_cast<unsigned>(time_source), "not a TimeSource");
  return c.result();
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

}  // namespace MANREG_ABI
}  // namespace manreg
