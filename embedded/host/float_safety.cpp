// The float controller (MANREG_CONTROL_FLOAT) on the safety inputs of tests/cpp/test_safety.cpp,
// scaled to float's range (max 3.4e38): every output finite whatever the input; sane inputs
// (finite, within 30 m and 30 m/s of the path) a success status; non-finite ones
// invalid_input; a failure always the level hover. Prints the counts; exit 1 on a violation.
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <vector>

#include "manreg/controller.hpp"

using namespace manreg;

static_assert(std::is_same_v<Real, float>, "float_safety tests the float build");

namespace {

constexpr Real kInf = std::numeric_limits<Real>::infinity();
constexpr Real kNaN = std::numeric_limits<Real>::quiet_NaN();

int violations = 0;

void check(bool ok, const char* what, int c, int k) {
  if (ok) return;
  if (violations < 20) std::printf("FAIL case %d step %d: %s\n", c, k, what);
  ++violations;
}

bool all_finite(const ControlOutput& o) {
  const AttitudeCommand& u = o.command;
  return std::isfinite(u.thrust) && std::isfinite(u.roll) && std::isfinite(u.pitch) &&
         std::isfinite(u.yaw_rate) && std::isfinite(o.tau) && o.z_ref.allFinite() &&
         o.mu.allFinite() && o.mu_applied.allFinite() && o.integral.allFinite() &&
         std::isfinite(o.lyapunov) && std::isfinite(o.projection.tau) &&
         std::isfinite(o.projection.cost);
}

bool is_safe_hover(const ControlOutput& o, Real hover_thrust) {
  return o.command.thrust == hover_thrust && o.command.roll == 0 && o.command.pitch == 0 &&
         o.command.yaw_rate == 0;
}

}  // namespace

int main() {
  const std::vector<Trajectory> trajectories = {
      Trajectory::circle(Vec3(0, 0, -1), 0.5f, 1.0f),
      Trajectory::line(Vec3(0, 0, -1), Vec3(1, 1, -2), 0.5f, 0.3f),
      Trajectory::lemniscate(Vec3(0, 0, -1), 1.0f, 0.5f, 6.0f),
      Trajectory::turn(Vec3(0, 0, -1), 0.0f, 1.2f, 0.5f, 2.0f, 2.0f, 0.3f, 1.0f),
  };
  constexpr TimeSource kSources[] = {TimeSource::clock, TimeSource::projection,
                                     TimeSource::time_stretch, TimeSource::leash,
                                     TimeSource::update_law};
  std::mt19937_64 engine(9009);
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  auto pick = [&](std::initializer_list<Real> values) {
    return *(values.begin() + static_cast<std::ptrdiff_t>(engine() % values.size()));
  };
  long steps = 0, sane = 0;
  int c = 0;
  for (const Trajectory& trajectory : trajectories) {
    for (TimeSource source : kSources) {
      for (bool pid : {false, true}) {
        ++c;
        ControllerConfig config;
        config.time_source = source;
        if (!pid) config.gains = Gains::crazyflie_pd();
        ConfigError error;
        std::optional<Controller> made = Controller::create(trajectory, config, error);
        if (!made) {
          std::printf("FAIL case %d: %s\n", c, error.what());
          return 1;
        }
        Controller& controller = *made;
        const Real hover = config.vehicle.hover_thrust();
        ControlOutput out;
        // Absurd times: a difference that overflows float is invalid_input, then normal steps.
        const Vec7 z0 = trajectory.state(0);
        controller.step(-3e38f, z0, out);
        check(all_finite(out), "non-finite output at t = -3e38", c, -1);
        Status s = controller.step(3e38f, z0, out);
        check(has(s, Status::invalid_input), "t - t_prev overflow not invalid_input", c, -1);
        check(is_safe_hover(out, hover), "overflow not the hover", c, -1);
        controller.reset(0);
        // A state whose cost overflows float: a failure with the hover, then recovery.
        for (Real scale : {1e19f, 1e25f, 1e30f, 3e38f}) {
          Vec7 z;
          z << scale, -scale, scale, 0, 0, 0, 0;
          s = controller.step(0, z, out);
          check(all_finite(out), "non-finite output at a huge state", c, -2);
          check(failed(s) && is_safe_hover(out, hover), "huge state not a failure", c, -2);
        }
        s = controller.step(0.01f, z0, out);
        check(!failed(s) && all_finite(out), "no recovery after a huge state", c, -2);
        // Random steps along the maneuver: sane states near the path, extreme ones, NaN, inf.
        controller.reset(0);
        Real t = 0;
        for (int k = 0; k < 200; ++k) {
          const Real u = unit(engine);
          bool sane_input = true;
          if (u < 0.05f) {
            t = pick({kNaN, kInf, -3e38f, 3e38f});
            sane_input = false;
          } else if (!std::isfinite(t) || std::abs(t) > 1e6f) {
            t = 0;
            controller.reset(0);
          } else {
            t += 0.01f;
          }
          const Real scale = pick({0, 1e-3f, 0.1f, 1, 30, 1e6f, 1e19f, 1e30f});
          Vec7 z = trajectory.state(std::fmod(std::max(t, Real(0)), trajectory.duration()));
          for (int i = 0; i < 7; ++i) z[i] += scale * (2 * unit(engine) - 1);
          if (scale > 30) sane_input = false;
          if (engine() % 20 == 0) {
            z[static_cast<int>(engine() % 7)] = pick({kNaN, kInf, -kInf});
            sane_input = false;
          }
          s = controller.step(t, z, out);
          ++steps;
          check(all_finite(out), "non-finite output", c, k);
          if (failed(s)) check(is_safe_hover(out, hover), "failure without the hover", c, k);
          if (!z.allFinite() || !std::isfinite(t))
            check(has(s, Status::invalid_input), "non-finite input not invalid_input", c, k);
          if (sane_input) {
            ++sane;
            check(!failed(s), "sane input without a success status", c, k);
          }
        }
      }
    }
  }
  std::printf("float_safety: %d controllers, %ld steps (%ld sane), violations %d\n", c, steps, sane,
              violations);
  return violations ? 1 : 0;
}
