// A fixed amount of work for instruction counting under valgrind (bench/callgrind.sh):
//   callgrind_driver SCENARIO COUNT
// Everything before the loop (trajectory, table, query set) is the same for every COUNT,
// so (Ir(COUNT) - Ir(0)) / COUNT is the instructions per call.
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "bench_support.hpp"
#include "manreg/controller.hpp"
#ifdef MANREG_BENCH_HAVE_SIMULATOR
#include "manreg/simulator.hpp"
#endif

namespace {

using manreg_bench::Shape;

template <typename T>
inline void keep(const T& value) noexcept {
  asm volatile("" : : "g"(&value) : "memory");
}

// The loops live in functions of their own (named timed_*) so that callgrind.sh can
// collect inside them alone (--toggle-collect) for its annotated profile.
__attribute__((noinline)) long timed_warm(const manreg::Projector& projector,
                                          const manreg_bench::QuerySet& q,
                                          manreg_bench::QueryWalk& walk, double tau, long count) {
  long evals = 0;
  for (long i = 0; i < count; ++i) {
    const manreg::ProjectionResult r = projector.project_warm(q.z[walk.next()], tau);
    tau = r.tau;
    evals += r.evaluations;
  }
  keep(tau);
  return evals;
}

__attribute__((noinline)) void timed_global(const manreg::Projector& projector,
                                            const manreg_bench::QuerySet& q, long count) {
  for (long i = 0; i < count; ++i)
    keep(projector.project_global(q.z[static_cast<std::size_t>(i) % q.size()]));
}

__attribute__((noinline)) void timed_controller(manreg_bench::ControllerReplay& replay,
                                                long count) {
  manreg::ControlOutput out;
  for (long i = 0; i < count; ++i) {
    replay.step(out);
    keep(out);
  }
}

// closed_loop: states from a closed-loop simulation (walked back and forth).
int warm(Shape shape, bool closed_loop, long count) {
  const manreg::Trajectory traj = manreg_bench::make_trajectory(shape);
  const manreg::Projector projector(traj, manreg_bench::metric());
#ifndef MANREG_BENCH_HAVE_SIMULATOR
  if (closed_loop) return 2;
#endif
  const manreg_bench::QuerySet q = manreg_bench::projection_queries(traj, closed_loop);
  manreg_bench::QueryWalk walk(q.size(), traj.periodic() && !closed_loop);
  const double tau0 = projector.project_global(q.z[0], 0.0).tau;
  const long evals = timed_warm(projector, q, walk, tau0, count);
  if (count > 0) std::printf("evaluations/query %.3f\n", static_cast<double>(evals) / count);
  return 0;
}

int global(Shape shape, int table_size, long count) {
  const manreg::Trajectory traj = manreg_bench::make_trajectory(shape);
  manreg::ProjectorOptions options;
  options.table_size = table_size;
  const manreg::Projector projector(traj, manreg_bench::metric(), options);
  const manreg_bench::QuerySet q = manreg_bench::make_queries(traj);
  timed_global(projector, q, count);
  return 0;
}

int controller(Shape shape, manreg::TimeSource source, long count) {
  manreg_bench::ControllerReplay replay(manreg_bench::make_trajectory(shape), source);
  timed_controller(replay, count);
  return 0;
}

#ifdef MANREG_BENCH_HAVE_SIMULATOR
__attribute__((noinline)) void timed_simulator(manreg::Simulator& sim, long count) {
  for (long i = 0; i < count; ++i) keep(sim.step());
}

// 20 s flights of bench_sweep.py's spec (seeds 0, 1, ...). One simulator is built before the
// loop so that the hover model it caches (built once per maneuver) is not counted.
__attribute__((noinline)) void timed_fly(const manreg::FlightSpec& spec, long count) {
  manreg::FlightSpec s = spec;
  manreg::FlightRecorder recorder;
  for (long i = 0; i < count; ++i) {
    manreg_bench::with_seed(s, static_cast<std::uint64_t>(i));
    keep(manreg::fly(s, recorder));
  }
}

int fly(manreg::TimeSource source, long count) {
  const manreg::FlightSpec spec = manreg_bench::fly20s_spec(source, 500.0);
  const manreg::Simulator warm(manreg::Controller(*spec.prototype), spec.simulator);
  timed_fly(spec, count);
  return 0;
}

int simulator(long count) {
  manreg::ControllerConfig config;
  manreg::Simulator sim(manreg_bench::make_trajectory(Shape::circle), config);
  timed_simulator(sim, count);
  return 0;
}
#endif

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr,
                 "usage: callgrind_driver SCENARIO COUNT\n"
                 "  SCENARIO: warm_circle warm_figure8 warm_turn warm_sim_circle warm_sim_figure8\n"
                 "            global_circle_10000 global_figure8_10000 "
                 "controller_regulation_circle controller_tracking_circle simulator_circle\n"
                 "            fly_clock fly_projection fly_update_law (20 s flights at 500 Hz)\n");
    return 2;
  }
  const std::string s = argv[1];
  const long n = std::atol(argv[2]);
  if (s == "warm_circle") return warm(Shape::circle, false, n);
  if (s == "warm_figure8") return warm(Shape::figure8, false, n);
  if (s == "warm_turn") return warm(Shape::turn, false, n);
  if (s == "warm_sim_circle") return warm(Shape::circle, true, n);
  if (s == "warm_sim_figure8") return warm(Shape::figure8, true, n);
  if (s == "global_circle_10000") return global(Shape::circle, 10000, n);
  if (s == "global_figure8_10000") return global(Shape::figure8, 10000, n);
  if (s == "controller_regulation_circle")
    return controller(Shape::circle, manreg::TimeSource::projection, n);
  if (s == "controller_tracking_circle")
    return controller(Shape::circle, manreg::TimeSource::clock, n);
#ifdef MANREG_BENCH_HAVE_SIMULATOR
  if (s == "simulator_circle") return simulator(n);
  if (s == "fly_clock") return fly(manreg::TimeSource::clock, n);
  if (s == "fly_projection") return fly(manreg::TimeSource::projection, n);
  if (s == "fly_update_law") return fly(manreg::TimeSource::update_law, n);
#endif
  std::fprintf(stderr, "unknown scenario %s\n", s.c_str());
  return 2;
}
