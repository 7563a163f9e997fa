// Projection operator: warm (control loop) as latency and as throughput, global scan
// over tables of 1e3..1e5 samples, and the cost function alone.
#include <benchmark/benchmark.h>

#include <vector>

#include "bench_support.hpp"

namespace {

using manreg::ProjectionResult;
using manreg::ProjectionStatus;
using manreg::Projector;
using manreg::ProjectorOptions;
using manreg_bench::Shape;

void report_work(benchmark::State& state, long iterations, long evaluations, long fallbacks) {
  using benchmark::Counter;
  state.counters["iter/query"] = Counter(static_cast<double>(iterations), Counter::kAvgIterations);
  state.counters["evals/query"] =
      Counter(static_cast<double>(evaluations), Counter::kAvgIterations);
  state.counters["fallback/query"] =
      Counter(static_cast<double>(fallbacks), Counter::kAvgIterations);
}

// Latency: every query starts from the previous answer, so consecutive queries cannot
// overlap in the CPU; the time per iteration is the time of one query.
void BM_ProjectWarmLatency(benchmark::State& state, Shape shape) {
  const manreg::Trajectory traj = manreg_bench::make_trajectory(shape);
  const Projector projector(traj, manreg_bench::metric());
  const manreg_bench::QuerySet q = manreg_bench::make_queries(traj);
  manreg_bench::QueryWalk walk(q.size(), traj.periodic());
  double tau = projector.project_global(q.z[0], 0.0).tau;
  long iterations = 0, evaluations = 0, fallbacks = 0;
  for (auto _ : state) {
    const ProjectionResult r = projector.project_warm(q.z[walk.next()], tau);
    tau = r.tau;
    iterations += r.iterations;
    evaluations += r.evaluations;
    fallbacks += r.status == ProjectionStatus::fell_back_to_global;
    // Not DoNotOptimize(tau): with GCC and benchmark 1.7.1 that breaks the warm chain.
    benchmark::DoNotOptimize(r);
  }
  report_work(state, iterations, evaluations, fallbacks);
}

// Throughput: the same queries with their previous answers known up front, so the CPU is
// free to run consecutive queries at once (what project_sequence over a log can reach).
void BM_ProjectWarmThroughput(benchmark::State& state, Shape shape) {
  const manreg::Trajectory traj = manreg_bench::make_trajectory(shape);
  const Projector projector(traj, manreg_bench::metric());
  const manreg_bench::QuerySet q = manreg_bench::make_queries(traj);
  std::vector<std::size_t> order;
  std::vector<double> tau_prev;
  {
    manreg_bench::QueryWalk walk(q.size(), traj.periodic());
    double tau = projector.project_global(q.z[0], 0.0).tau;
    for (std::size_t i = 0; i < 2 * q.size(); ++i) {
      const std::size_t k = walk.next();
      order.push_back(k);
      tau_prev.push_back(tau);
      tau = projector.project_warm(q.z[k], tau).tau;
    }
  }
  std::size_t i = 0;
  long iterations = 0, evaluations = 0, fallbacks = 0;
  for (auto _ : state) {
    const ProjectionResult r = projector.project_warm(q.z[order[i]], tau_prev[i]);
    i = i + 1 == order.size() ? 0 : i + 1;
    iterations += r.iterations;
    evaluations += r.evaluations;
    fallbacks += r.status == ProjectionStatus::fell_back_to_global;
    benchmark::DoNotOptimize(r);
  }
  report_work(state, iterations, evaluations, fallbacks);
}

// Global search: the whole table is scanned, then the best minima are polished.
void BM_ProjectGlobal(benchmark::State& state, Shape shape) {
  const manreg::Trajectory traj = manreg_bench::make_trajectory(shape);
  ProjectorOptions options;
  options.table_size = static_cast<int>(state.range(0));
  const Projector projector(traj, manreg_bench::metric(), options);
  const manreg_bench::QuerySet q = manreg_bench::make_queries(traj);
  std::size_t k = 0;
  long iterations = 0, evaluations = 0, fallbacks = 0;
  for (auto _ : state) {
    const ProjectionResult r = projector.project_global(q.z[k]);
    k = k + 1 == q.size() ? 0 : k + 1;
    iterations += r.iterations;
    evaluations += r.evaluations;
    benchmark::DoNotOptimize(r);
  }
  report_work(state, iterations, evaluations, fallbacks);
  // Seconds per table sample (shown as e.g. 1.3n = 1.3 ns), scan plus polish.
  state.counters["time/sample"] = benchmark::Counter(
      static_cast<double>(projector.table_size()),
      benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}

void BM_Cost(benchmark::State& state, Shape shape) {
  const manreg::Trajectory traj = manreg_bench::make_trajectory(shape);
  const Projector projector(traj, manreg_bench::metric());
  const manreg_bench::QuerySet q = manreg_bench::make_queries(traj);
  std::size_t k = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(projector.cost(q.z[k], q.tau[k]));
    k = k + 1 == q.size() ? 0 : k + 1;
  }
}

void BM_ProjectorConstruct(benchmark::State& state, Shape shape) {
  const manreg::Trajectory traj = manreg_bench::make_trajectory(shape);
  ProjectorOptions options;
  options.table_size = static_cast<int>(state.range(0));
  for (auto _ : state) {
    Projector projector(traj, manreg_bench::metric(), options);
    benchmark::DoNotOptimize(projector.table_size());
  }
}

#define MANREG_SHAPES(BM, ...)                                \
  BENCHMARK_CAPTURE(BM, circle, Shape::circle) __VA_ARGS__;   \
  BENCHMARK_CAPTURE(BM, figure8, Shape::figure8) __VA_ARGS__; \
  BENCHMARK_CAPTURE(BM, turn, Shape::turn) __VA_ARGS__

MANREG_SHAPES(BM_ProjectWarmLatency);
MANREG_SHAPES(BM_ProjectWarmThroughput);
MANREG_SHAPES(
    BM_ProjectGlobal, ->Arg(1000)->Arg(10000)->Arg(100000)->Unit(benchmark::kMicrosecond));
MANREG_SHAPES(BM_Cost);
BENCHMARK_CAPTURE(BM_ProjectorConstruct, circle, Shape::circle)
    ->Arg(2000)
    ->Arg(100000)
    ->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
