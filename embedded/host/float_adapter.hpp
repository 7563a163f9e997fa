// A float manreg::Controller behind plain C++ types, so that a double translation unit (the
// simulator's) can fly it: the control headers are included only by float_adapter.cpp, which
// is compiled against the float library (manreg::f32); doubles are converted at the boundary.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

namespace float_adapter {

// What one float step gives the simulator's log, widened to double (exactly).
struct StepOutput {
  double tau = 0.0;
  double thrust = 0.0, roll = 0.0, pitch = 0.0, yaw_rate = 0.0;  // the attitude command
  double z_ref[7] = {0, 0, 0, 0, 0, 0, 0};
  std::uint32_t status = 0;            // manreg::Status bits
  std::uint8_t projection_status = 0;  // manreg::ProjectionStatus
  double lyapunov = 0.0;
};

// The ControllerConfig fields the scenarios set (the rest: the defaults, Crazyflie vehicle and
// the default gains, as run_scenario).
struct Options {
  bool projection_time = true;  // TimeSource::projection, else TimeSource::clock
  bool paper_rejection = true;  // DisturbanceRejection::paper, else the default observer
  double max_thrust = 0.0;      // N, 0: the vehicle's
};

class FloatController {
 public:
  // Trajectory::circle(center, radius, speed, 0, 0, direction) in float. On a bad
  // configuration: null, and `error` says which value.
  static std::unique_ptr<FloatController> circle(const double center[3], double radius,
                                                 double speed, int direction,
                                                 const Options& options, std::string& error);
  // Trajectory::turn(start, heading, turn_angle, speed, leg_in, leg_out, corner_radius,
  // ramp_time).starting_at(start_at) in float.
  static std::unique_ptr<FloatController> turn(const double start[3], double heading,
                                               double turn_angle, double speed, double leg_in,
                                               double leg_out, double corner_radius,
                                               double ramp_time, double start_at,
                                               const Options& options, std::string& error);
  // Trajectory::try_from_crazyswarm_rows(rows, row_count, offset_ned, 1e-3) in float: rows of
  // 33 doubles, converted to float by the library.
  static std::unique_ptr<FloatController> crazyswarm(const double* rows, std::size_t row_count,
                                                     const double offset_ned[3],
                                                     const Options& options, std::string& error);
  ~FloatController();
  FloatController(const FloatController&) = delete;
  FloatController& operator=(const FloatController&) = delete;

  void reset(double t) noexcept;
  // One float step at (float) t on (float) z. Allocation-free.
  void step(double t, const double z[7], StepOutput& out) noexcept;

 private:
  struct Impl;
  friend struct Factory;
  explicit FloatController(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace float_adapter
