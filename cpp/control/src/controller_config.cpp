#include "manreg/controller_config.hpp"

#include <cmath>
#include <cstdint>

#include "manreg/real.hpp"
#include "require.hpp"

namespace manreg {
inline namespace MANREG_ABI {

namespace {

// The rules of the Real fields (one table instead of a call site per field).
enum class Test : std::uint8_t {
  positive,       // finite and > 0
  non_negative,   // finite and >= 0
  at_least_zero,  // >= 0, inf allowed
  above_zero,     // > 0, inf allowed
  bandwidth,      // in (0, 50]
};

bool passes(Test test, Real x) noexcept {
  switch (test) {
    case Test::positive:
      return std::isfinite(x) && x > 0.0;
    case Test::non_negative:
      return std::isfinite(x) && x >= 0.0;
    case Test::at_least_zero:
      return !std::isnan(x) && x >= 0.0;
    case Test::above_zero:
      return !std::isnan(x) && x > 0.0;
    case Test::bandwidth:
      return std::isfinite(x) && x > 0.0 && x <= 50.0;
  }
  return false;
}

struct Field {
  const char* name;
  Real ControllerConfig::*scalar;  // one value, or null:
  Vec3 ControllerConfig::*axes;    // three, named name[i]
  Test test;
  const char* what;
};

// In check order; max_thrust, disturbance_rejection and the integers come between (check()).
constexpr Field kFields[] = {
    {"integral_limit", nullptr, &ControllerConfig::integral_limit, Test::positive,
     "must be positive and finite"},
    // max_thrust
    {"branch_hysteresis", &ControllerConfig::branch_hysteresis, nullptr, Test::non_negative,
     "must be finite and >= 0"},
    {"max_rewind", &ControllerConfig::max_rewind, nullptr, Test::at_least_zero,
     "must be >= 0 (inf: no limit)"},
    {"arrival_radius", &ControllerConfig::arrival_radius, nullptr, Test::non_negative,
     "must be finite and >= 0"},
    {"observer_bandwidth", &ControllerConfig::observer_bandwidth, nullptr, Test::bandwidth,
     "must be in (0, 50] rad/s"},
    {"along_path_limit", &ControllerConfig::along_path_limit, nullptr, Test::non_negative,
     "must be finite and >= 0"},
    {"feedforward_limit", nullptr, &ControllerConfig::feedforward_limit, Test::positive,
     "must be positive and finite"},
    {"integration_band", &ControllerConfig::integration_band, nullptr, Test::above_zero,
     "must be > 0 (inf: no band)"},
    // disturbance_rejection
    {"rest_speed", &ControllerConfig::rest_speed, nullptr, Test::non_negative,
     "must be finite and >= 0"},
    {"stretch_xy_error_max", &ControllerConfig::stretch_xy_error_max, nullptr, Test::non_negative,
     "must be finite and >= 0"},
    {"stretch_z_error_max", &ControllerConfig::stretch_z_error_max, nullptr, Test::non_negative,
     "must be finite and >= 0"},
    {"leash_time", &ControllerConfig::leash_time, nullptr, Test::non_negative,
     "must be finite and >= 0"},
    {"update_gain", &ControllerConfig::update_gain, nullptr, Test::non_negative,
     "must be finite and >= 0"},
    {"update_rate_max", &ControllerConfig::update_rate_max, nullptr, Test::positive,
     "must be finite and > 0"},
};
constexpr int kAfterMaxThrust = 1;  // kFields[1]: branch_hysteresis
constexpr int kAfterRejection = 8;  // kFields[8]: rest_speed
constexpr int kFieldCount = static_cast<int>(sizeof kFields / sizeof kFields[0]);

void check_fields(detail::Checker& c, const ControllerConfig& config, int from, int to) noexcept {
  for (int f = from; f < to; ++f) {
    const Field& field = kFields[f];
    if (field.scalar) {
      const Real x = config.*field.scalar;
      c.require(passes(field.test, x), field.name, x, field.what);
    } else {
      const Vec3& v = config.*field.axes;
      for (int i = 0; i < 3; ++i)
        c.require(passes(field.test, v[i]), field.name, i, v[i], field.what);
    }
  }
}

}  // namespace

void ControllerConfig::validate() const { detail::raise_if(check()); }

ConfigError ControllerConfig::check() const noexcept {
  detail::Checker c("ControllerConfig.");
  c.add(vehicle.check());
  c.add(metric_error(gains));  // gains.check(), then P
  c.add(projector.check());
  check_fields(c, *this, 0, kAfterMaxThrust);
  if (!(std::isfinite(max_thrust) && max_thrust >= 0.0 &&
        !(max_thrust > 0.0 && max_thrust <= vehicle.hover_thrust())) &&
      !c.failed()) {
    detail::Message m;
    m << "ControllerConfig.max_thrust = " << max_thrust
      << ": must be 0 (the vehicle's limit) or above the hover thrust " << vehicle.hover_thrust()
      << " N";
    c.require_text(false, "max_thrust", max_thrust, m);
  }
  check_fields(c, *this, kAfterMaxThrust, kAfterRejection);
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
  check_fields(c, *this, kAfterRejection, kFieldCount);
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
