#include "manreg/maneuver_model.hpp"

#include <algorithm>
#include <cmath>
#include <utility>
#include "cold.hpp"
#include "manreg/real.hpp"

namespace manreg {
inline namespace MANREG_ABI {

namespace {

const ControllerConfig& validated(const ControllerConfig& config) {
  config.validate();
  return config;
}

VehicleParams with_thrust_limit(const VehicleParams& vehicle, Real max_thrust) {
  VehicleParams v = vehicle;
  if (max_thrust > 0.0) v.motor_thrust_max = max_thrust / 4.0;
  return v;
}

}  // namespace

ArcLengthTable::ArcLengthTable(const Trajectory& trajectory, int samples)
    : samples_(std::max(samples, 1)),
      duration_(trajectory.duration()),
      periodic_(trajectory.periodic()) {
  if (periodic_) return;
  end_position_ = trajectory.state(duration_).head<3>();
  arc_length_.resize(static_cast<std::size_t>(samples_) + 1);
  arc_length_[0] = 0.0;
  Vec3 previous = trajectory.state(0.0).head<3>();
  for (int i = 1; i <= samples_; ++i) {
    const Vec3 p = trajectory.state(duration_ * i / samples_).head<3>();
    arc_length_[static_cast<std::size_t>(i)] =
        arc_length_[static_cast<std::size_t>(i - 1)] + (p - previous).norm();
    previous = p;
  }
}

MemoryUse ArcLengthTable::memory(const Trajectory& trajectory, int samples) noexcept {
  if (trajectory.periodic()) return {};
  return memory_block(static_cast<std::size_t>(std::max(samples, 1)) + 1, sizeof(Real));
}

Real ArcLengthTable::remaining_length(Real tau) const noexcept {
  if (arc_length_.empty() || !std::isfinite(tau)) return 0.0;
  const Real x = std::min<Real>(std::max<Real>(tau / duration_, 0.0), 1.0) * samples_;
  const int i = std::min(static_cast<int>(x), samples_ - 1);
  const Real f = x - i;
  const Real at = (1.0 - f) * arc_length_[static_cast<std::size_t>(i)] +
                  f * arc_length_[static_cast<std::size_t>(i + 1)];
  return std::max<Real>(arc_length_.back() - at, 0.0);
}

MANREG_COLD ManeuverModel::ManeuverModel(Trajectory trajectory, const ControllerConfig& config)
    : config_(validated(config)),
      command_vehicle_(with_thrust_limit(config.vehicle, config.max_thrust)),
      command_limits_(command_vehicle_),
      metric_(lyapunov_metric(config.gains)),
      projector_(std::move(trajectory), metric_.P_z,
                 with_branch_hysteresis(config.projector, config.branch_hysteresis, metric_)),
      arc_length_(projector_.trajectory(), config.arc_length_samples) {}

MANREG_COLD ConfigError ManeuverModel::check(const Trajectory& trajectory,
                                             const ControllerConfig& config) {
  const ConfigError bad = config.check();
  if (!bad.ok()) return bad;
  const LyapunovMetric metric = lyapunov_metric(config.gains);  // cannot throw: checked
  return Projector::check(
      trajectory, metric.P_z,
      with_branch_hysteresis(config.projector, config.branch_hysteresis, metric));
}

MANREG_COLD std::shared_ptr<const ManeuverModel> ManeuverModel::create(
    Trajectory trajectory, const ControllerConfig& config, ConfigError& error) {
  error = check(trajectory, config);
  if (!error.ok()) return nullptr;
  return std::make_shared<const ManeuverModel>(std::move(trajectory), config);
}

MemoryUse ManeuverModel::memory(const Trajectory& trajectory,
                                const ControllerConfig& config) noexcept {
  // make_shared's one block: the control block (a vtable pointer and two counts) then the
  // model at its alignment.
  constexpr std::size_t header = (sizeof(void*) + 8 + alignof(ManeuverModel) - 1) /
                                 alignof(ManeuverModel) * alignof(ManeuverModel);
  MemoryUse use{header + sizeof(ManeuverModel), 1};
  // LyapunovMetric::P_full (Eigen's aligned malloc: up to 16 bytes more to align it).
  const std::size_t n = config.gains.has_integral() ? 10 : 7;
  use += MemoryUse{n * n * sizeof(Real) + 16, 1};
  use += Projector::memory(trajectory, config.projector.table_size);
  use += ArcLengthTable::memory(trajectory, config.arc_length_samples);
  return use;
}

MemoryPlan ManeuverModel::plan_memory(const Trajectory& trajectory, const ControllerConfig& config,
                                      std::size_t bytes, std::size_t overhead) noexcept {
  const bool periodic = trajectory.periodic();
  const Real T = trajectory.duration();
  const int arc_cap = std::max(config.arc_length_samples, 2);
  auto plan = [&](int n) {
    MemoryPlan p;
    p.table_size = n;
    p.arc_length_samples = std::max(2, std::min(arc_cap, n - 1));  // the same spacing
    p.table_spacing = periodic ? T / n : T / (n - 1);
    p.arc_length_spacing = periodic ? 0.0 : T / p.arc_length_samples;
    p.use = memory(trajectory, p.applied(config));
    p.fits = p.use.total(overhead) <= bytes;
    return p;
  };
  constexpr int kSmallest = 8;  // ProjectorOptions::table_size's least
  int hi = config.projector.table_size > 0 ? config.projector.table_size : 2000;
  MemoryPlan best = plan(kSmallest);
  if (!best.fits) return best;
  const MemoryPlan top = plan(hi);
  if (top.fits) return top;
  int lo = kSmallest;  // fits; hi does not (memory grows with n)
  while (hi - lo > 1) {
    const int mid = lo + (hi - lo) / 2;
    const MemoryPlan p = plan(mid);
    if (p.fits) {
      lo = mid;
      best = p;
    } else {
      hi = mid;
    }
  }
  return best;
}

MANREG_COLD std::shared_ptr<const ManeuverModel> ManeuverModel::make(
    Trajectory trajectory, const ControllerConfig& config) {
  return std::make_shared<const ManeuverModel>(std::move(trajectory), config);
}

}  // namespace MANREG_ABI
}  // namespace manreg
