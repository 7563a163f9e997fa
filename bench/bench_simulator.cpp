// Closed-loop simulation: one physics step (1 kHz RK4 with the 500 Hz attitude loop and
// the 100 Hz outer controller folded in), a whole 20 s circle with logging, and a sweep's
// 20 s flight (fly: metrics while flying, no log) at 1 kHz and 500 Hz physics.
#include <benchmark/benchmark.h>

#include <cstdint>
#include <memory>
#include <vector>

#include "bench_support.hpp"
#include "manreg/flight_metrics.hpp"
#include "manreg/simulator.hpp"

namespace {

using manreg_bench::Shape;

manreg::Simulator make_simulator(Shape shape, manreg::TimeSource source) {
  manreg::ControllerConfig controller;
  controller.time_source = source;
  return manreg::Simulator(manreg_bench::make_trajectory(shape), controller);
}

void BM_SimulatorStep(benchmark::State& state, Shape shape, manreg::TimeSource source) {
  manreg::Simulator sim = make_simulator(shape, source);
  const long steps_per_run = 20000;  // 20 s; then start again
  for (auto _ : state) {
    if (sim.step_count() >= steps_per_run || sim.stopped()) {
      state.PauseTiming();
      sim.reset();
      state.ResumeTiming();
    }
    benchmark::DoNotOptimize(sim.step());
  }
  state.counters["steps/s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

// 20 s at 1 kHz, logging every step into a log that already has the capacity.
void BM_SimulatorRun20s(benchmark::State& state, Shape shape, manreg::TimeSource source) {
  manreg::Simulator sim = make_simulator(shape, source);
  manreg::SimLog log;
  log.resize(sim.log_capacity(20.0));
  for (auto _ : state) {
    sim.reset();
    sim.run(20.0, log);
    benchmark::DoNotOptimize(log.t.data());
  }
  state.counters["steps/s"] = benchmark::Counter(20000.0 * static_cast<double>(state.iterations()),
                                                 benchmark::Counter::kIsRate);
}

// bench_sweep.py's flight: the paper's 0.25 m circle at 0.1 m/s for 20 s, 1 s of hover, the
// paper's inner law without rotor drag, wind 0.5 m/s with 0.2 m/s gusts, 1 mm mocap noise,
// metrics at 500 Hz against a 400-vertex path; one seed per iteration.
void BM_Fly20s(benchmark::State& state, manreg::TimeSource source, double physics_rate) {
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
  manreg::FlightRecorder recorder;
  std::uint64_t seed = 0;
  for (auto _ : state) {
    manreg::Wind wind;
    wind.mean = Vec3(0.5, 0.0, 0.0);
    wind.gust_intensity = 0.2;
    wind.seed = spec.simulator.seed = seed++;
    spec.disturbances = {wind};
    benchmark::DoNotOptimize(manreg::fly(spec, recorder));
  }
  state.counters["flights/s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

BENCHMARK_CAPTURE(BM_Fly20s, clock_1kHz, manreg::TimeSource::clock, 1000.0)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Fly20s, clock_500Hz, manreg::TimeSource::clock, 500.0)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Fly20s, projection_1kHz, manreg::TimeSource::projection, 1000.0)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Fly20s, projection_500Hz, manreg::TimeSource::projection, 500.0)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_SimulatorStep, regulation_circle, Shape::circle,
                  manreg::TimeSource::projection);
BENCHMARK_CAPTURE(BM_SimulatorStep, tracking_circle, Shape::circle, manreg::TimeSource::clock);
BENCHMARK_CAPTURE(BM_SimulatorStep, regulation_figure8, Shape::figure8,
                  manreg::TimeSource::projection);
BENCHMARK_CAPTURE(BM_SimulatorRun20s, regulation_circle, Shape::circle,
                  manreg::TimeSource::projection)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_SimulatorRun20s, tracking_circle, Shape::circle, manreg::TimeSource::clock)
    ->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
