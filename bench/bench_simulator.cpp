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

// bench_sweep.py's flight (manreg_bench::fly20s_spec), one seed per iteration.
void BM_Fly20s(benchmark::State& state, manreg::TimeSource source, double physics_rate) {
  manreg::FlightSpec spec = manreg_bench::fly20s_spec(source, physics_rate);
  manreg::FlightRecorder recorder;
  std::uint64_t seed = 0;
  for (auto _ : state) {
    manreg_bench::with_seed(spec, seed++);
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
BENCHMARK_CAPTURE(BM_Fly20s, update_law_500Hz, manreg::TimeSource::update_law, 500.0)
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
