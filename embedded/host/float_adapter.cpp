// The float side of float_adapter.hpp: compiled against manreg_control_host_float
// (MANREG_CONTROL_FLOAT), so manreg::Real is float here and every type is manreg::f32's.
#include "float_adapter.hpp"

#include <optional>
#include <utility>

#include "manreg/controller.hpp"
#include "manreg/trajectory.hpp"

static_assert(sizeof(manreg::Real) == sizeof(float), "float_adapter.cpp needs the float library");

namespace float_adapter {

struct FloatController::Impl {
  explicit Impl(manreg::Controller c) : controller(std::move(c)) {}
  manreg::Controller controller;
  manreg::ControlOutput out{};
};

namespace {

using manreg::Real;

manreg::Vec3 vec3(const double v[3]) {
  return manreg::Vec3(static_cast<Real>(v[0]), static_cast<Real>(v[1]), static_cast<Real>(v[2]));
}

manreg::ControllerConfig config_of(const Options& options) {
  manreg::ControllerConfig config;
  config.time_source =
      options.projection_time ? manreg::TimeSource::projection : manreg::TimeSource::clock;
  if (options.paper_rejection) config.disturbance_rejection = manreg::DisturbanceRejection::paper;
  config.max_thrust = static_cast<Real>(options.max_thrust);
  return config;
}

}  // namespace

FloatController::FloatController(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
FloatController::~FloatController() = default;

struct Factory {
  static std::unique_ptr<FloatController> make(manreg::Trajectory trajectory,
                                               const Options& options, std::string& error);
};

std::unique_ptr<FloatController> Factory::make(manreg::Trajectory trajectory,
                                               const Options& options, std::string& error) {
  manreg::ConfigError e;
  std::optional<manreg::Controller> c =
      manreg::Controller::create(std::move(trajectory), config_of(options), e);
  if (!c) {
    error = e.message;
    return nullptr;
  }
  return std::unique_ptr<FloatController>(
      new FloatController(std::make_unique<FloatController::Impl>(std::move(*c))));
}

std::unique_ptr<FloatController> FloatController::circle(const double center[3], double radius,
                                                         double speed, int direction,
                                                         const Options& options,
                                                         std::string& error) {
  return Factory::make(manreg::Trajectory::circle(vec3(center), static_cast<Real>(radius),
                                                  static_cast<Real>(speed), 0, 0, direction),
                       options, error);
}

std::unique_ptr<FloatController> FloatController::turn(const double start[3], double heading,
                                                       double turn_angle, double speed,
                                                       double leg_in, double leg_out,
                                                       double corner_radius, double ramp_time,
                                                       double start_at, const Options& options,
                                                       std::string& error) {
  return Factory::make(
      manreg::Trajectory::turn(vec3(start), static_cast<Real>(heading),
                               static_cast<Real>(turn_angle), static_cast<Real>(speed),
                               static_cast<Real>(leg_in), static_cast<Real>(leg_out),
                               static_cast<Real>(corner_radius), static_cast<Real>(ramp_time))
          .starting_at(static_cast<Real>(start_at)),
      options, error);
}

std::unique_ptr<FloatController> FloatController::crazyswarm(const double* rows,
                                                             std::size_t row_count,
                                                             const double offset_ned[3],
                                                             const Options& options,
                                                             std::string& error) {
  manreg::ConfigError e;
  std::optional<manreg::Trajectory> trajectory = manreg::Trajectory::try_from_crazyswarm_rows(
      rows, row_count, vec3(offset_ned), static_cast<Real>(1e-3), e);
  if (!trajectory) {
    error = e.message;
    return nullptr;
  }
  return Factory::make(std::move(*trajectory), options, error);
}

void FloatController::reset(double t) noexcept { impl_->controller.reset(static_cast<Real>(t)); }

void FloatController::step(double t, const double z[7], StepOutput& out) noexcept {
  manreg::Vec7 zf;
  for (int i = 0; i < 7; ++i) zf[i] = static_cast<Real>(z[i]);
  manreg::ControlOutput& o = impl_->out;
  impl_->controller.step(static_cast<Real>(t), zf, o);
  out.tau = o.tau;
  out.thrust = o.command.thrust;
  out.roll = o.command.roll;
  out.pitch = o.command.pitch;
  out.yaw_rate = o.command.yaw_rate;
  for (int i = 0; i < 7; ++i) out.z_ref[i] = o.z_ref[i];
  out.status = static_cast<std::uint32_t>(o.status);
  out.projection_status = static_cast<std::uint8_t>(o.projection.status);
  out.lyapunov = o.lyapunov;
}

}  // namespace float_adapter
