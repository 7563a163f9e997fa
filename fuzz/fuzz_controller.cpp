// Controller::step on a fuzzed configuration that validation accepts and fuzzed states and
// times: every output is finite, whatever the status; non-finite input is invalid_input;
// a failure status always comes with the safe level hover.
#include <cmath>

#include "fuzz_support.hpp"
#include "manreg/controller.hpp"

namespace {

double positive(FuzzedDataProvider& in, double typical) {
  if (in.ConsumeIntegralInRange<int>(0, 7) == 0) return manreg_fuzz::any_double(in);
  return typical * std::pow(10.0, in.ConsumeFloatingPointInRange<double>(-6.0, 6.0));
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace manreg;
  FuzzedDataProvider in(data, size);
  ControllerConfig config;
  config.vehicle.motor_thrust_min =
      in.ConsumeBool() ? 0.0 : std::abs(manreg_fuzz::moderate(in, 0.07));
  config.vehicle.max_tilt = in.ConsumeFloatingPointInRange<double>(1e-9, 1.5707963);
  if (in.ConsumeBool()) {
    for (int i = 0; i < 3; ++i) {
      config.gains.kp[i] = positive(in, 5.0);
      config.gains.kd[i] = positive(in, 4.0);
      config.gains.ki[i] = in.ConsumeBool() ? 0.0 : positive(in, 1.0);
    }
    config.gains.kpsi = positive(in, 5.0);
  }
  config.time_source = in.ConsumeBool() ? TimeSource::clock : TimeSource::projection;
  if (in.ConsumeBool()) config.max_thrust = std::abs(manreg_fuzz::moderate(in, 1.0));
  if (in.ConsumeBool()) config.rest_speed = std::abs(manreg_fuzz::moderate(in, 0.1));
  if (in.ConsumeBool()) config.max_rewind = std::abs(manreg_fuzz::any_double(in));
  if (in.ConsumeBool()) config.arrival_radius = std::abs(manreg_fuzz::moderate(in, 0.1));
  if (in.ConsumeBool()) config.integral_limit = Vec3::Constant(positive(in, 1.0));
  config.project_with_integral = in.ConsumeBool();
  // Mostly small projection tables (0 = the default size, slow to build under sanitizers).
  config.projector.table_size =
      in.ConsumeIntegralInRange<int>(0, 15) == 0 ? 0 : in.ConsumeIntegralInRange<int>(8, 128);
  try {
    config.validate();
  } catch (const std::invalid_argument&) {
    return 0;
  }
  auto trajectory = manreg_fuzz::trajectory(in);
  if (!trajectory) trajectory = Trajectory::circle(Vec3(0, 0, -1), 0.5, 0.5);
  // What validate() accepts, the constructor builds: an exception here is a finding.
  std::optional<Controller> controller;
  controller.emplace(*trajectory, config);
  ControlOutput out;
  const double hover = config.vehicle.hover_thrust();
  double t = manreg_fuzz::moderate(in, 10.0);
  while (in.remaining_bytes() > 0) {
    Vec7 z;
    for (int i = 0; i < 7; ++i) z[i] = manreg_fuzz::moderate(in, 3.0);
    t = in.ConsumeIntegralInRange<int>(0, 7) == 0 ? manreg_fuzz::any_double(in)
                                                  : t + std::abs(manreg_fuzz::moderate(in, 0.02));
    const Status s = controller->step(t, z, out);
    MANREG_FUZZ_CHECK(Controller::output_finite(out));
    MANREG_FUZZ_CHECK(std::isfinite(out.command.thrust) && std::isfinite(out.command.roll) &&
                      std::isfinite(out.command.pitch) && std::isfinite(out.command.yaw_rate));
    if (!std::isfinite(t) || !z.allFinite()) MANREG_FUZZ_CHECK(has(s, Status::invalid_input));
    if (failed(s)) {
      MANREG_FUZZ_CHECK(out.command.thrust == hover && out.command.roll == 0.0 &&
                        out.command.pitch == 0.0 && out.command.yaw_rate == 0.0);
    }
    if (!std::isfinite(t)) t = 0.0;
  }
  return 0;
}
