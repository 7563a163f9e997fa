// Feedback linearization alone, and one full controller step (projection or clock,
// PID law, feedback linearization with saturation) as the 100 Hz loop calls it.
#include <benchmark/benchmark.h>

#include <random>
#include <vector>

#include "bench_support.hpp"
#include "manreg/controller.hpp"
#include "manreg/feedback_linearization.hpp"

namespace {

using manreg_bench::Shape;

void BM_FeedbackLinearize(benchmark::State& state) {
  const manreg::VehicleParams vehicle;
  // Virtual inputs around hover, some beyond the tilt and thrust limits.
  std::mt19937_64 rng(7);
  std::normal_distribution<double> normal(0.0, 3.0);
  std::vector<manreg::Vec4, Eigen::aligned_allocator<manreg::Vec4>> mu(1024);
  std::vector<double> yaw(1024);
  for (int k = 0; k < 1024; ++k) {
    mu[k] = manreg::Vec4(normal(rng), normal(rng), normal(rng), 0.3 * normal(rng));
    yaw[k] = 0.5 * normal(rng);
  }
  manreg::AttitudeCommand out;
  manreg::Vec4 applied;
  std::size_t k = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(manreg::feedback_linearize(vehicle, yaw[k], mu[k], out, &applied));
    benchmark::DoNotOptimize(out);
    benchmark::DoNotOptimize(applied);
    k = (k + 1) & 1023;
  }
}

// States: those a closed-loop simulation measured (when the simulator is built), else the
// synthetic control-loop set (manreg_bench::ControllerReplay).
void BM_ControllerStep(benchmark::State& state, Shape shape, manreg::TimeSource source) {
  manreg_bench::ControllerReplay replay(manreg_bench::make_trajectory(shape), source);
  manreg::ControlOutput out;
  long iterations = 0, evaluations = 0, fallbacks = 0;
  for (auto _ : state) {
    replay.step(out);
    iterations += out.projection.iterations;
    evaluations += out.projection.evaluations;
    fallbacks += out.projection.status == manreg::ProjectionStatus::fell_back_to_global;
    benchmark::DoNotOptimize(out);
  }
  using benchmark::Counter;
  state.counters["iter/step"] = Counter(static_cast<double>(iterations), Counter::kAvgIterations);
  state.counters["evals/step"] = Counter(static_cast<double>(evaluations), Counter::kAvgIterations);
  state.counters["fallback/step"] =
      Counter(static_cast<double>(fallbacks), Counter::kAvgIterations);
}

BENCHMARK(BM_FeedbackLinearize);
BENCHMARK_CAPTURE(BM_ControllerStep, tracking_circle, Shape::circle, manreg::TimeSource::clock);
BENCHMARK_CAPTURE(BM_ControllerStep, regulation_circle, Shape::circle,
                  manreg::TimeSource::projection);
BENCHMARK_CAPTURE(BM_ControllerStep, tracking_figure8, Shape::figure8, manreg::TimeSource::clock);
BENCHMARK_CAPTURE(BM_ControllerStep, regulation_figure8, Shape::figure8,
                  manreg::TimeSource::projection);
BENCHMARK_CAPTURE(BM_ControllerStep, regulation_turn, Shape::turn, manreg::TimeSource::projection);

}  // namespace

BENCHMARK_MAIN();
