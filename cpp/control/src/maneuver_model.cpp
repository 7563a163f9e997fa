#include "manreg/maneuver_model.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

namespace manreg {

namespace {

const ControllerConfig& validated(const ControllerConfig& config) {
  config.validate();
  return config;
}

VehicleParams with_thrust_limit(const VehicleParams& vehicle, double max_thrust) {
  VehicleParams v = vehicle;
  if (max_thrust > 0.0) v.motor_thrust_max = max_thrust / 4.0;
  return v;
}

}  // namespace

ArcLengthTable::ArcLengthTable(const Trajectory& trajectory)
    : duration_(trajectory.duration()), periodic_(trajectory.periodic()) {
  if (periodic_) return;
  end_position_ = trajectory.state(duration_).head<3>();
  arc_length_.resize(kSamples + 1);
  arc_length_[0] = 0.0;
  Vec3 previous = trajectory.state(0.0).head<3>();
  for (int i = 1; i <= kSamples; ++i) {
    const Vec3 p = trajectory.state(duration_ * i / kSamples).head<3>();
    arc_length_[static_cast<std::size_t>(i)] =
        arc_length_[static_cast<std::size_t>(i - 1)] + (p - previous).norm();
    previous = p;
  }
}

double ArcLengthTable::remaining_length(double tau) const noexcept {
  if (arc_length_.empty() || !std::isfinite(tau)) return 0.0;
  const double x = std::min(std::max(tau / duration_, 0.0), 1.0) * kSamples;
  const int i = std::min(static_cast<int>(x), kSamples - 1);
  const double f = x - i;
  const double at = (1.0 - f) * arc_length_[static_cast<std::size_t>(i)] +
                    f * arc_length_[static_cast<std::size_t>(i + 1)];
  return std::max(arc_length_.back() - at, 0.0);
}

ManeuverModel::ManeuverModel(Trajectory trajectory, const ControllerConfig& config)
    : config_(validated(config)),
      command_vehicle_(with_thrust_limit(config.vehicle, config.max_thrust)),
      command_limits_(command_vehicle_),
      metric_(lyapunov_metric(config.gains)),
      projector_(std::move(trajectory), metric_.P_z,
                 with_branch_hysteresis(config.projector, config.branch_hysteresis, metric_)),
      arc_length_(projector_.trajectory()) {}

ConfigError ManeuverModel::check(const Trajectory& trajectory, const ControllerConfig& config) {
  const ConfigError bad = config.check();
  if (!bad.ok()) return bad;
  const LyapunovMetric metric = lyapunov_metric(config.gains);  // cannot throw: checked
  return Projector::check(
      trajectory, metric.P_z,
      with_branch_hysteresis(config.projector, config.branch_hysteresis, metric));
}

std::shared_ptr<const ManeuverModel> ManeuverModel::create(Trajectory trajectory,
                                                           const ControllerConfig& config,
                                                           ConfigError& error) {
  error = check(trajectory, config);
  if (!error.ok()) return nullptr;
  return std::make_shared<const ManeuverModel>(std::move(trajectory), config);
}

std::shared_ptr<const ManeuverModel> ManeuverModel::make(Trajectory trajectory,
                                                         const ControllerConfig& config) {
  return std::make_shared<const ManeuverModel>(std::move(trajectory), config);
}

}  // namespace manreg
