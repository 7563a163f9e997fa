// What is fixed for one maneuver flown with one configuration: the trajectory, the Lyapunov
// metric P, the projector with its sample table, the arc-length table and the command limits.
// Built once and immutable, it is shared (std::shared_ptr<const ManeuverModel>) by any number
// of Controllers, one per vehicle, each holding only its own flight's state (the model/data
// split of Pinocchio and crocoddyl).
//
//   auto model = ManeuverModel::make(Trajectory::circle(...), config);
//   std::vector<Controller> fleet(n, Controller(model));   // one table for all n
#pragma once

#include <memory>
#include <vector>

#include "manreg/controller_config.hpp"
#include "manreg/feedback_linearization.hpp"
#include "manreg/gains.hpp"
#include "manreg/memory.hpp"
#include "manreg/projection.hpp"
#include "manreg/real.hpp"
#include "manreg/trajectory.hpp"
#include "manreg/types.hpp"
#include "manreg/vehicle.hpp"

namespace manreg {
inline namespace MANREG_ABI {

// Path length along a finite maneuver, tabulated at `samples` even steps of tau (the arrival
// rule and remaining_length read it). Empty for a periodic maneuver.
class ArcLengthTable {
 public:
  static constexpr int kDefaultSamples = 1024;  // ControllerConfig::arc_length_samples

  explicit ArcLengthTable(const Trajectory& trajectory, int samples = kDefaultSamples);
  // The heap it holds: samples + 1 doubles for a finite maneuver, nothing for a periodic one.
  static MemoryUse memory(const Trajectory& trajectory, int samples) noexcept;

  // Path length from tau to the end of a finite maneuver (0 for a periodic one), m.
  Real remaining_length(Real tau) const noexcept;
  const Vec3& end_position() const noexcept { return end_position_; }  // p_d(T), finite only
  Real duration() const noexcept { return duration_; }
  bool periodic() const noexcept { return periodic_; }

 private:
  std::vector<Real> arc_length_;  // from tau = 0, samples_ + 1 entries (finite only)
  int samples_ = 0;
  Vec3 end_position_ = Vec3::Zero();
  Real duration_ = 0.0;
  bool periodic_ = false;
};

// Table sizes for a memory budget (ManeuverModel::plan_memory) and what they cost and give.
struct MemoryPlan {
  bool fits = false;   // false: even the smallest tables exceed the budget (sizes: smallest)
  int table_size = 0;  // ProjectorOptions::table_size
  int arc_length_samples = 0;     // ControllerConfig::arc_length_samples
  Real table_spacing = 0.0;       // s between projection samples: the warm window's unit and the
                                  // branch-and-bound's cells (answers stay certified at any size)
  Real arc_length_spacing = 0.0;  // s between arc-length samples (0: periodic, no table)
  MemoryUse use;                  // the model's heap at these sizes (ManeuverModel::memory)
  // config with these sizes.
  ControllerConfig applied(ControllerConfig config) const noexcept {
    config.projector.table_size = table_size;
    config.arc_length_samples = arc_length_samples;
    return config;
  }
};

class ManeuverModel {
 public:
  // Validates `config` (std::invalid_argument naming the bad value), then builds the tables.
  ManeuverModel(Trajectory trajectory, const ControllerConfig& config);
  static std::shared_ptr<const ManeuverModel> make(Trajectory trajectory,
                                                   const ControllerConfig& config);
  // The factory that does not throw for a bad value (the embedded path): null and `error`
  // naming the value, or the model. check: what the constructor would refuse.
  static std::shared_ptr<const ManeuverModel> create(Trajectory trajectory,
                                                     const ControllerConfig& config,
                                                     ConfigError& error);
  static ConfigError check(const Trajectory& trajectory, const ControllerConfig& config);

  // The heap ManeuverModel::make(trajectory, config) holds once built (the make_shared block
  // included), predicted from the sizes: an upper bound, exact but for the projector's knot
  // lists. Construction needs more while it runs (the sample jets, the tube's grid).
  static MemoryUse memory(const Trajectory& trajectory, const ControllerConfig& config) noexcept;
  // The largest projection table (up to config.projector.table_size, or the automatic 2000
  // when 0) whose model fits in `bytes` of heap, MemoryUse::total(overhead) counted; the
  // arc-length table at the same spacing, at most config.arc_length_samples. Bisection on
  // memory(): no allocation.
  static MemoryPlan plan_memory(const Trajectory& trajectory, const ControllerConfig& config,
                                std::size_t bytes, std::size_t overhead = 16) noexcept;
  // Shared, never copied: a copy would build nothing new but double the tables.
  ManeuverModel(const ManeuverModel&) = delete;
  ManeuverModel& operator=(const ManeuverModel&) = delete;

  const ControllerConfig& config() const noexcept { return config_; }
  const Trajectory& trajectory() const noexcept { return projector_.trajectory(); }
  const LyapunovMetric& metric() const noexcept { return metric_; }
  // Its options are config().projector with the branch hysteresis applied.
  const Projector& projector() const noexcept { return projector_; }
  const ArcLengthTable& arc_length() const noexcept { return arc_length_; }
  // config().vehicle with config().max_thrust applied, and its limits.
  const VehicleParams& command_vehicle() const noexcept { return command_vehicle_; }
  const CommandLimits& command_limits() const noexcept { return command_limits_; }
  // Path length of a finite maneuver from tau to its end (0 for a periodic one), m.
  Real remaining_length(Real tau) const noexcept { return arc_length_.remaining_length(tau); }

 private:
  ControllerConfig config_;
  VehicleParams command_vehicle_;
  CommandLimits command_limits_;
  LyapunovMetric metric_;
  Projector projector_;
  ArcLengthTable arc_length_;
};

}  // namespace MANREG_ABI
}  // namespace manreg
