// Shared fixtures for the benchmarks: the maneuvers, the metric, and query sets that
// look like a control loop (a vehicle near the curve, one query per 100 Hz step).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "manreg/controller.hpp"
#include "manreg/gains.hpp"
#include "manreg/projection.hpp"
#include "manreg/trajectory.hpp"
#ifdef MANREG_BENCH_HAVE_SIMULATOR
#include <cstdint>
#include <memory>

#include "manreg/flight_metrics.hpp"
#include "manreg/simulator.hpp"
#endif

namespace manreg_bench {

inline std::string data_dir() {
  if (const char* env = std::getenv("MANREG_DATA_DIR")) return env;
  return MANREG_DEFAULT_DATA_DIR;
}

inline std::string figure8_path() {
  return data_dir() + "/crazyswarm2__crazyflie_examples__crazyflie_examples__data__figure8.csv";
}

enum class Shape { circle, figure8, turn };

inline const char* name(Shape s) {
  switch (s) {
    case Shape::circle:
      return "circle";
    case Shape::figure8:
      return "figure8";
    case Shape::turn:
      return "turn";
  }
  return "?";
}

// 1 m circle at 1 m/s, 1 m up; the Crazyswarm figure8 1 m up; a 90 degree turn at 1 m/s.
inline manreg::Trajectory make_trajectory(Shape s) {
  using manreg::Trajectory;
  using manreg::Vec3;
  switch (s) {
    case Shape::circle:
      return Trajectory::circle(Vec3(0, 0, -1), 1.0, 1.0);
    case Shape::figure8:
      return Trajectory::from_crazyswarm_csv(figure8_path(), Vec3(0, 0, -1));
    case Shape::turn:
      return Trajectory::turn(Vec3(0, 0, -1), 0.0, manreg::kPi / 2, 1.0, 3.0, 3.0, 0.5, 1.0);
  }
  throw std::invalid_argument("shape");
}

// The controller's metric (default Crazyflie PID gains): what the control loop projects with.
inline manreg::Mat7 metric() { return manreg::lyapunov_metric(manreg::Gains{}).P_z; }

// The states a 100 Hz control loop sees while following the maneuver: z_k = z_d(tau_k) +
// a smooth tracking error (a few sinusoids per axis with periods of 1-4 s, about
// `position_error` m and the matching velocity error) + white mocap noise; tau_k = k dt.
// A periodic maneuver gets one lap (dt adjusted so that it closes), a finite one all of it.
struct QuerySet {
  std::vector<manreg::Vec7, Eigen::aligned_allocator<manreg::Vec7>> z;
  std::vector<double> tau;
  double dt = 0.0;
  std::size_t size() const { return z.size(); }
};

inline QuerySet make_queries(const manreg::Trajectory& traj, double control_rate = 100.0,
                             double position_error = 0.05, double yaw_error = 0.05,
                             double position_noise = 0.001, double velocity_noise = 0.01,
                             unsigned seed = 12345) {
  QuerySet q;
  const double T = traj.duration();
  std::size_t n;
  if (traj.periodic()) {
    n = static_cast<std::size_t>(std::max(1.0, std::round(T * control_rate)));
    q.dt = T / static_cast<double>(n);
  } else {
    q.dt = 1.0 / control_rate;
    n = static_cast<std::size_t>(std::floor(T / q.dt)) + 1;
  }
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  constexpr int kWaves = 3;
  double amp[4][kWaves], w[4][kWaves], phase[4][kWaves];
  for (int a = 0; a < 4; ++a) {
    for (int k = 0; k < kWaves; ++k) {
      amp[a][k] = (a < 3 ? position_error : yaw_error) * (0.4 + 0.4 * uniform(rng));
      w[a][k] = 2.0 * manreg::kPi / (1.0 + 3.0 * uniform(rng));
      phase[a][k] = 2.0 * manreg::kPi * uniform(rng);
    }
  }
  for (std::size_t i = 0; i < n; ++i) {
    const double tau = static_cast<double>(i) * q.dt;
    manreg::Vec7 z = traj.state(tau);
    for (int a = 0; a < 4; ++a) {
      double e = 0.0, de = 0.0;
      for (int k = 0; k < kWaves; ++k) {
        e += amp[a][k] * std::sin(w[a][k] * tau + phase[a][k]);
        de += amp[a][k] * w[a][k] * std::cos(w[a][k] * tau + phase[a][k]);
      }
      if (a < 3) {
        z[a] += e + position_noise * normal(rng);
        z[3 + a] += de + velocity_noise * normal(rng);
      } else {
        z[6] += e;
      }
    }
    q.z.push_back(z);
    q.tau.push_back(tau);
  }
  return q;
}

#ifdef MANREG_BENCH_HAVE_SIMULATOR
// The states the outer controller really measured in a closed-loop simulation (1 kHz
// physics, 500 Hz attitude, 100 Hz controller, mocap noise 1 mm / 1 cm/s), sampled at the
// controller's rate: the most faithful input for timing Controller::step. tau_k = t_k.
inline QuerySet closed_loop_queries(const manreg::Trajectory& traj, manreg::TimeSource source,
                                    double duration) {
  manreg::ControllerConfig controller;
  controller.time_source = source;
  manreg::SimulatorConfig config;
  config.position_noise = 0.001;
  config.velocity_noise = 0.01;
  manreg::Simulator sim(traj, controller, config);
  const manreg::SimLog log = sim.run(duration);
  const int every = config.physics_per_controller();
  QuerySet q;
  q.dt = every / config.physics_rate;
  for (int k = 0; k < log.size(); k += every) {
    manreg::Vec7 z;
    z << log.p[3 * k], log.p[3 * k + 1], log.p[3 * k + 2], log.v[3 * k], log.v[3 * k + 1],
        log.v[3 * k + 2], log.rpy[3 * k + 2];
    q.z.push_back(z);
    q.tau.push_back(log.t[k]);
  }
  return q;
}
#endif

// Closed-loop states when the simulator is built, otherwise the synthetic set.
inline QuerySet controller_queries(const manreg::Trajectory& traj, manreg::TimeSource source) {
#ifdef MANREG_BENCH_HAVE_SIMULATOR
  return closed_loop_queries(traj, source, traj.periodic() ? 20.0 : traj.duration());
#else
  (void)source;
  return make_queries(traj);
#endif
}

// Controller::step replaying controller_queries as a control loop: forward; at the end the
// controller restarts (one global projection per replay, 2000 steps on the circle, ~730 on
// the figure8). The caller counts what it wants from `out`.
class ControllerReplay {
 public:
  ControllerReplay(
      const manreg::Trajectory& traj, manreg::TimeSource source,
      manreg::DisturbanceRejection rejection = manreg::ControllerConfig{}.disturbance_rejection)
      : controller_(traj, config(source, rejection)), queries_(controller_queries(traj, source)) {}
  void step(manreg::ControlOutput& out) noexcept {
    if (next_ == queries_.size()) {
      next_ = 0;
      controller_.reset();
    }
    controller_.step(queries_.tau[next_], queries_.z[next_], out);
    ++next_;
  }

 private:
  static manreg::ControllerConfig config(manreg::TimeSource source,
                                         manreg::DisturbanceRejection rejection) {
    manreg::ControllerConfig c;
    c.time_source = source;
    c.disturbance_rejection = rejection;
    return c;
  }
  manreg::Controller controller_;
  QuerySet queries_;
  std::size_t next_ = 0;
};

// The warm-projection query set: closed-loop (maneuver regulation) or synthetic.
inline QuerySet projection_queries(const manreg::Trajectory& traj, bool closed_loop) {
  return closed_loop ? controller_queries(traj, manreg::TimeSource::projection)
                     : make_queries(traj);
}

// Walks a query set as a control loop would: forward, and for a periodic maneuver on into
// the next lap; a finite one is walked back and forth so the chain of warm starts never
// jumps (each step moves the true tau by one dt either way).
class QueryWalk {
 public:
  QueryWalk(std::size_t n, bool periodic) : n_(n), periodic_(periodic) {}
  std::size_t next() noexcept {
    const std::size_t k = k_;
    if (periodic_) {
      k_ = k_ + 1 == n_ ? 0 : k_ + 1;
    } else if (forward_) {
      if (k_ + 1 == n_)
        forward_ = false;
      else
        ++k_;
    } else {
      if (k_ == 0)
        forward_ = true;
      else
        --k_;
    }
    return k;
  }

 private:
  std::size_t n_;
  bool periodic_;
  std::size_t k_ = 0;
  bool forward_ = true;
};

#ifdef MANREG_BENCH_HAVE_SIMULATOR
// bench_sweep.py's flight: the paper's 0.25 m circle at 0.1 m/s for 20 s, 1 s of hover, the
// paper's inner law without rotor drag, 1 mm mocap noise, metrics at 500 Hz against a
// 400-vertex path, the controller copied from one prototype. with_seed() adds the wind
// (0.5 m/s, 0.2 m/s gusts) of one seed.
inline manreg::FlightSpec fly20s_spec(manreg::TimeSource source, double physics_rate) {
  using manreg::Vec3;
  const manreg::Trajectory trajectory =
      manreg::Trajectory::circle(Vec3(0.0, 0.0, -1.0), 0.25, 0.1, 0.0, 0.0, 1);
  std::vector<Vec3> vertices;
  for (int i = 0; i < 400; ++i)
    vertices.push_back(trajectory.state(trajectory.duration() * i / 399.0).head<3>());
  manreg::FlightSpec spec{trajectory};
  spec.controller.time_source = source;
  spec.controller.disturbance_rejection = manreg::DisturbanceRejection::paper;
  spec.simulator.physics_rate = physics_rate;
  spec.simulator.position_noise = 0.001;
  spec.simulator.rotor_drag = false;
  spec.simulator.controller_start = 1.0;
  spec.metrics.t_eval = 1.0;
  spec.metrics.sample_every = static_cast<int>(physics_rate / 500.0);
  spec.path = std::make_shared<const manreg::PathDistance>(vertices);
  spec.prototype = std::make_shared<const manreg::Controller>(trajectory, spec.controller);
  return spec;
}

inline void with_seed(manreg::FlightSpec& spec, std::uint64_t seed) {
  manreg::Wind wind;
  wind.mean = manreg::Vec3(0.5, 0.0, 0.0);
  wind.gust_intensity = 0.2;
  wind.seed = spec.simulator.seed = seed;
  spec.disturbances = {wind};
}
#endif

}  // namespace manreg_bench
