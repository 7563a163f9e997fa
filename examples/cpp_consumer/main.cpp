// One maneuver-regulation step on the paper's circle, as a flight stack would call it.
#include <cstdio>
#include <manreg/manreg.hpp>

int main() {
  using namespace manreg;
  const Trajectory circle = Trajectory::circle(Vec3(0.0, 0.0, -1.0), 0.25, 0.1);
  ControllerConfig config;  // Crazyflie vehicle and gains
  config.time_source = TimeSource::projection;
  Controller controller(circle, config);  // validates; throws on bad configuration

  Vec7 z;  // measured [p; v; psi]: hovering at p_d(0), 2 cm off
  z << 0.27, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0;
  ControlOutput out;                                   // caller-owned, reused every step
  const Status status = controller.step(0.0, z, out);  // noexcept, allocation-free
  std::printf(
      "tau %.6f s  thrust %.5f N  roll %.5f rad  pitch %.5f rad  yaw rate %.5f rad/s  status %u\n",
      out.tau, out.command.thrust, out.command.roll, out.command.pitch, out.command.yaw_rate,
      static_cast<unsigned>(status));
  return any(status & Status::invalid_input) ? 1 : 0;
}
