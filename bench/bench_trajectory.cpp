// Trajectory evaluation: the flat-output jet (controller), the state jet (projection)
// and the state alone, at taus spread over the maneuver.
#include <benchmark/benchmark.h>

#include <vector>

#include "bench_support.hpp"

namespace {

using manreg_bench::Shape;

std::vector<double> spread_taus(const manreg::Trajectory& traj) {
  // A stride through the maneuver that is not a multiple of any piece duration, so a
  // piecewise curve changes piece often (a branch predictor cannot learn the piece).
  std::vector<double> taus;
  const double T = traj.duration();
  for (int k = 0; k < 1024; ++k) taus.push_back(std::fmod(0.6180339887 * T * k, T));
  return taus;
}

void BM_EvaluateFlat(benchmark::State& state, Shape shape) {
  const manreg::Trajectory traj = manreg_bench::make_trajectory(shape);
  const std::vector<double> taus = spread_taus(traj);
  manreg::FlatOutput out;
  std::size_t k = 0;
  for (auto _ : state) {
    traj.evaluate(taus[k], out);
    benchmark::DoNotOptimize(out);
    k = (k + 1) & 1023;
  }
}

void BM_EvaluateStateJet(benchmark::State& state, Shape shape) {
  const manreg::Trajectory traj = manreg_bench::make_trajectory(shape);
  const std::vector<double> taus = spread_taus(traj);
  manreg::StateJet out;
  std::size_t k = 0;
  for (auto _ : state) {
    traj.evaluate_state(taus[k], out);
    benchmark::DoNotOptimize(out);
    k = (k + 1) & 1023;
  }
}

// Neighbouring taus (a control loop): the piece lookup sees the same piece each time.
void BM_EvaluateStateJetSequential(benchmark::State& state, Shape shape) {
  const manreg::Trajectory traj = manreg_bench::make_trajectory(shape);
  const double dt = traj.duration() / 1024.0;
  manreg::StateJet out;
  std::size_t k = 0;
  for (auto _ : state) {
    traj.evaluate_state(dt * static_cast<double>(k), out);
    benchmark::DoNotOptimize(out);
    k = (k + 1) & 1023;
  }
}

void BM_State(benchmark::State& state, Shape shape) {
  const manreg::Trajectory traj = manreg_bench::make_trajectory(shape);
  const std::vector<double> taus = spread_taus(traj);
  std::size_t k = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(traj.state(taus[k]));
    k = (k + 1) & 1023;
  }
}

#define MANREG_SHAPES(BM)                         \
  BENCHMARK_CAPTURE(BM, circle, Shape::circle);   \
  BENCHMARK_CAPTURE(BM, figure8, Shape::figure8); \
  BENCHMARK_CAPTURE(BM, turn, Shape::turn)

MANREG_SHAPES(BM_EvaluateFlat);
MANREG_SHAPES(BM_EvaluateStateJet);
MANREG_SHAPES(BM_EvaluateStateJetSequential);
MANREG_SHAPES(BM_State);

}  // namespace

BENCHMARK_MAIN();
