// Per-query latency distribution (p50 / p99 / max) of the real-time calls, which Google
// Benchmark's averages hide. Each call is timed alone with the TSC (lfence-fenced rdtsc /
// rdtscp), the timer's own overhead subtracted; --batch B times B calls at once instead.
//   latency [--quick] [--queries N] [--repeats R] [--batch B] [--markdown] [--filter SUBSTR]
#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#if defined(__x86_64__) || defined(__i386__)
#include <x86intrin.h>
#define MANREG_HAVE_TSC 1
#endif

#include "bench_support.hpp"
#include "manreg/controller.hpp"
#include "manreg/feedback_linearization.hpp"
#ifdef MANREG_BENCH_HAVE_SIMULATOR
#include "manreg/simulator.hpp"
#endif

namespace {

using manreg_bench::Shape;

// ---- timer -------------------------------------------------------------------------------

inline std::uint64_t ticks_begin() noexcept {
#ifdef MANREG_HAVE_TSC
  _mm_lfence();
  const std::uint64_t t = __rdtsc();
  _mm_lfence();
  return t;
#else
  return std::chrono::steady_clock::now().time_since_epoch().count();
#endif
}

inline std::uint64_t ticks_end() noexcept {
#ifdef MANREG_HAVE_TSC
  unsigned aux;
  const std::uint64_t t = __rdtscp(&aux);
  _mm_lfence();
  return t;
#else
  return std::chrono::steady_clock::now().time_since_epoch().count();
#endif
}

// Nanoseconds per tick, against the steady clock over 100 ms.
double ns_per_tick() {
#ifdef MANREG_HAVE_TSC
  using clock = std::chrono::steady_clock;
  const auto c0 = clock::now();
  const std::uint64_t t0 = ticks_begin();
  while (clock::now() - c0 < std::chrono::milliseconds(100)) {
  }
  const auto c1 = clock::now();
  const std::uint64_t t1 = ticks_end();
  return std::chrono::duration<double, std::nano>(c1 - c0).count() / static_cast<double>(t1 - t0);
#else
  return std::chrono::duration<double, std::nano>(std::chrono::steady_clock::duration(1)).count();
#endif
}

double g_ns_per_tick = 1.0;
double g_overhead_ticks = 0.0;  // median of an empty timed region

template <typename T>
inline void keep(const T& value) noexcept {
  asm volatile("" : : "g"(&value) : "memory");
}

double percentile(std::vector<double>& v, double q) {
  const std::size_t k = std::min(v.size() - 1, static_cast<std::size_t>(q * (v.size() - 1) + 0.5));
  std::nth_element(v.begin(), v.begin() + static_cast<long>(k), v.end());
  return v[k];
}

// ---- harness -----------------------------------------------------------------------------

struct Options {
  int queries = 20000;
  int repeats = 7;
  int batch = 1;
  bool markdown = false;
  std::string filter;
};

struct Row {
  std::string name;
  double mean = 0, p50 = 0, p99 = 0, max = 0;     // ns per call
  double p50_lo = 0, p50_hi = 0;                  // spread of the repeats' medians
  double evals = -1, iters = -1, fallbacks = -1;  // per call, projection only
  double target_p50 = 0, target_p99 = 0;          // ns; 0 = none
  bool target_on_mean = false;                    // a throughput target: judge the mean
};

std::vector<Row> g_rows;

double median(std::vector<double> v) { return percentile(v, 0.5); }

// Times `call(i)` for i = 0.. queries-1, `repeats` times (after one untimed warm-up pass).
template <typename Call>
Row measure(const Options& o, const std::string& name, Call&& call) {
  Row row;
  row.name = name;
  const int batch = std::max(1, o.batch);
  const int samples = std::max(1, o.queries / batch);
  std::vector<double> ns(static_cast<std::size_t>(samples));
  std::vector<double> p50s, p99s, means;
  long i = 0;
  for (int k = 0; k < samples * batch; ++k) call(i++);  // warm caches and predictors
  for (int r = 0; r < o.repeats; ++r) {
    double sum = 0.0;
    for (int s = 0; s < samples; ++s) {
      const std::uint64_t t0 = ticks_begin();
      for (int b = 0; b < batch; ++b) call(i++);
      const std::uint64_t t1 = ticks_end();
      const double t = std::max(0.0, static_cast<double>(t1 - t0) - g_overhead_ticks);
      ns[static_cast<std::size_t>(s)] = t * g_ns_per_tick / batch;
      sum += ns[static_cast<std::size_t>(s)];
    }
    means.push_back(sum / samples);
    row.max = std::max(row.max, *std::max_element(ns.begin(), ns.end()));
    p99s.push_back(percentile(ns, 0.99));
    p50s.push_back(percentile(ns, 0.50));
  }
  row.mean = median(means);
  row.p50 = median(p50s);
  row.p99 = median(p99s);
  row.p50_lo = *std::min_element(p50s.begin(), p50s.end());
  row.p50_hi = *std::max_element(p50s.begin(), p50s.end());
  return row;
}

bool selected(const Options& o, const std::string& name) {
  return o.filter.empty() || name.find(o.filter) != std::string::npos;
}

// ---- scenarios ---------------------------------------------------------------------------

// closed_loop: the states of a closed-loop simulation instead of the synthetic set.
void warm_projection(const Options& o, Shape shape, bool closed_loop, double target_p50,
                     double target_p99) {
  const std::string name = std::string("project_warm chained, ") + manreg_bench::name(shape) +
                           (closed_loop ? " (sim states)" : "");
  if (!selected(o, name)) return;
  const manreg::Trajectory traj = manreg_bench::make_trajectory(shape);
  const manreg::Projector projector(traj, manreg_bench::metric());
#ifndef MANREG_BENCH_HAVE_SIMULATOR
  if (closed_loop) return;
#endif
  const manreg_bench::QuerySet q = manreg_bench::projection_queries(traj, closed_loop);
  // A closed-loop record is walked back and forth too (it does not close on itself).
  manreg_bench::QueryWalk walk(q.size(), traj.periodic() && !closed_loop);
  double tau = projector.project_global(q.z[0], 0.0).tau;
  long calls = 0, evals = 0, iters = 0, fallbacks = 0;
  Row row = measure(o, name, [&](long) {
    const manreg::ProjectionResult r = projector.project_warm(q.z[walk.next()], tau);
    tau = r.tau;
    ++calls;
    evals += r.evaluations;
    iters += r.iterations;
    fallbacks += r.status == manreg::ProjectionStatus::fell_back_to_global;
  });
  row.evals = static_cast<double>(evals) / calls;
  row.iters = static_cast<double>(iters) / calls;
  row.fallbacks = static_cast<double>(fallbacks) / calls;
  row.target_p50 = target_p50;
  row.target_p99 = target_p99;
  g_rows.push_back(row);
}

void global_projection(const Options& o, Shape shape, int table_size, double target_p50) {
  const std::string name = std::string("project_global N=") + std::to_string(table_size) + ", " +
                           manreg_bench::name(shape);
  if (!selected(o, name)) return;
  const manreg::Trajectory traj = manreg_bench::make_trajectory(shape);
  manreg::ProjectorOptions options;
  options.table_size = table_size;
  const manreg::Projector projector(traj, manreg_bench::metric(), options);
  const manreg_bench::QuerySet q = manreg_bench::make_queries(traj);
  Options oo = o;
  oo.queries = std::max(200, o.queries / std::max(1, table_size / 1000));  // keep it short
  long calls = 0, evals = 0, iters = 0;
  Row row = measure(oo, name, [&](long i) {
    const manreg::ProjectionResult r =
        projector.project_global(q.z[static_cast<std::size_t>(i) % q.size()]);
    keep(r);
    ++calls;
    evals += r.evaluations;
    iters += r.iterations;
  });
  row.evals = static_cast<double>(evals) / calls;
  row.iters = static_cast<double>(iters) / calls;
  row.target_p50 = target_p50;
  g_rows.push_back(row);
}

void evaluate_state(const Options& o, Shape shape) {
  const std::string name = std::string("Trajectory::evaluate_state, ") + manreg_bench::name(shape);
  if (!selected(o, name)) return;
  const manreg::Trajectory traj = manreg_bench::make_trajectory(shape);
  const double T = traj.duration();
  std::vector<double> taus;
  for (int k = 0; k < 1024; ++k) taus.push_back(std::fmod(0.6180339887 * T * k, T));
  manreg::StateJet jet;
  g_rows.push_back(measure(o, name, [&](long i) {
    traj.evaluate_state(taus[static_cast<std::size_t>(i & 1023)], jet);
    keep(jet);
  }));
}

void feedback_linearization(const Options& o) {
  const std::string name = "feedback_linearize";
  if (!selected(o, name)) return;
  const manreg::VehicleParams vehicle;
  std::vector<manreg::Vec4, Eigen::aligned_allocator<manreg::Vec4>> mu;
  for (int k = 0; k < 1024; ++k)
    mu.emplace_back(std::sin(k * 1.3) * 3, std::cos(k * 0.7) * 3, std::sin(k * 0.11) * 5, 0.2);
  manreg::AttitudeCommand out;
  manreg::Vec4 applied;
  g_rows.push_back(measure(o, name, [&](long i) {
    manreg::feedback_linearize(vehicle, 0.3, mu[static_cast<std::size_t>(i & 1023)], out, &applied);
    keep(out);
    keep(applied);
  }));
}

void controller_step(const Options& o, Shape shape, manreg::TimeSource source, double target_p50,
                     bool paper_law = false) {
  const std::string name = std::string("Controller::step ") +
                           (source == manreg::TimeSource::clock ? "tracking, " : "regulation, ") +
                           manreg_bench::name(shape) + (paper_law ? ", paper law" : "");
  if (!selected(o, name)) return;
  manreg_bench::ControllerReplay replay(manreg_bench::make_trajectory(shape), source,
                                        paper_law
                                            ? manreg::DisturbanceRejection::paper
                                            : manreg::ControllerConfig{}.disturbance_rejection);
  manreg::ControlOutput out;
  long calls = 0, evals = 0, iters = 0, fallbacks = 0;
  Row row = measure(o, name, [&](long) {
    replay.step(out);
    keep(out);
    ++calls;
    evals += out.projection.evaluations;
    iters += out.projection.iterations;
    fallbacks += out.projection.status == manreg::ProjectionStatus::fell_back_to_global;
  });
  if (source == manreg::TimeSource::projection) {
    row.evals = static_cast<double>(evals) / calls;
    row.iters = static_cast<double>(iters) / calls;
    row.fallbacks = static_cast<double>(fallbacks) / calls;
  }
  row.target_p50 = target_p50;
  g_rows.push_back(row);
}

#ifdef MANREG_BENCH_HAVE_SIMULATOR
void simulator_step(const Options& o, manreg::TimeSource source, double target_mean) {
  const std::string name = std::string("Simulator::step ") +
                           (source == manreg::TimeSource::clock ? "tracking" : "regulation") +
                           ", circle";
  if (!selected(o, name)) return;
  manreg::ControllerConfig config;
  config.time_source = source;
  manreg::Simulator sim(manreg_bench::make_trajectory(Shape::circle), config);
  // Long enough to see every phase of the 10-step controller cycle many times; reset
  // (untimed inside the loop only in the sense that it is rare: once per 20 s).
  Options oo = o;
  oo.queries = std::max(o.queries, 20000);
  Row row = measure(oo, name, [&](long) {
    if (sim.step_count() >= 20000 || sim.stopped()) sim.reset();
    keep(sim.step());
  });
  row.target_p50 = target_mean;
  row.target_on_mean = true;
  g_rows.push_back(row);
}
#endif

// ---- output ------------------------------------------------------------------------------

const char* verdict(const Row& r) {
  if (r.target_p50 <= 0) return "";
  const bool p50_ok = (r.target_on_mean ? r.mean : r.p50) <= r.target_p50;
  const bool p99_ok = r.target_p99 <= 0 || r.p99 <= r.target_p99;
  return p50_ok && p99_ok ? "met" : "MISSED";
}

std::string fmt(double v, const char* f = "%.1f") {
  if (v < 0) return "";
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

void print(const Options& o) {
  if (o.markdown) {
    std::printf(
        "| call | mean ns | p50 ns (repeats) | p99 ns | max ns | evals | iters | fallback | target "
        "p50/p99 (sim: mean) | |\n");
    std::printf("|---|---:|---:|---:|---:|---:|---:|---:|---|---|\n");
    for (const Row& r : g_rows) {
      const std::string target =
          r.target_p50 > 0 ? fmt(r.target_p50, "%.0f") +
                                 (r.target_p99 > 0 ? " / " + fmt(r.target_p99, "%.0f") : "")
                           : "";
      std::printf("| %s | %s | %s (%s-%s) | %s | %s | %s | %s | %s | %s | %s |\n", r.name.c_str(),
                  fmt(r.mean).c_str(), fmt(r.p50).c_str(), fmt(r.p50_lo, "%.0f").c_str(),
                  fmt(r.p50_hi, "%.0f").c_str(), fmt(r.p99).c_str(), fmt(r.max, "%.0f").c_str(),
                  fmt(r.evals, "%.2f").c_str(), fmt(r.iters, "%.2f").c_str(),
                  fmt(r.fallbacks, "%.4f").c_str(), target.c_str(), verdict(r));
    }
    return;
  }
  std::printf("%-44s %9s %9s %11s %9s %10s %6s %6s %8s %12s\n", "call", "mean ns", "p50 ns",
              "p50 spread", "p99 ns", "max ns", "evals", "iters", "fallback", "target");
  for (const Row& r : g_rows) {
    const std::string spread = fmt(r.p50_lo, "%.0f") + "-" + fmt(r.p50_hi, "%.0f");
    const std::string target = r.target_p50 > 0
                                   ? fmt(r.target_p50, "%.0f") +
                                         (r.target_p99 > 0 ? "/" + fmt(r.target_p99, "%.0f") : "") +
                                         " " + verdict(r)
                                   : "";
    std::printf("%-44s %9s %9s %11s %9s %10s %6s %6s %8s %12s\n", r.name.c_str(),
                fmt(r.mean).c_str(), fmt(r.p50).c_str(), spread.c_str(), fmt(r.p99).c_str(),
                fmt(r.max, "%.0f").c_str(), fmt(r.evals, "%.2f").c_str(),
                fmt(r.iters, "%.2f").c_str(), fmt(r.fallbacks, "%.4f").c_str(), target.c_str());
  }
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  for (int a = 1; a < argc; ++a) {
    const std::string arg = argv[a];
    auto value = [&]() -> const char* {
      if (a + 1 >= argc) {
        std::fprintf(stderr, "%s needs a value\n", arg.c_str());
        std::exit(2);
      }
      return argv[++a];
    };
    if (arg == "--quick") {
      o.queries = 2000;
      o.repeats = 3;
    } else if (arg == "--queries") {
      o.queries = std::atoi(value());
    } else if (arg == "--repeats") {
      o.repeats = std::atoi(value());
    } else if (arg == "--batch") {
      o.batch = std::atoi(value());
    } else if (arg == "--markdown") {
      o.markdown = true;
    } else if (arg == "--filter") {
      o.filter = value();
    } else {
      std::fprintf(stderr,
                   "usage: latency [--quick] [--queries N] [--repeats R] [--batch B] "
                   "[--markdown] [--filter SUBSTR]\n");
      return arg == "--help" || arg == "-h" ? 0 : 2;
    }
  }
  if (o.queries < 1 || o.repeats < 1 || o.batch < 1) {
    std::fprintf(stderr, "queries, repeats and batch must be positive\n");
    return 2;
  }

  g_ns_per_tick = ns_per_tick();
  {
    std::vector<double> empty;
    for (int k = 0; k < 10001; ++k) {
      const std::uint64_t t0 = ticks_begin();
      const std::uint64_t t1 = ticks_end();
      empty.push_back(static_cast<double>(t1 - t0));
    }
    g_overhead_ticks = median(empty);
  }
  std::printf(
      "timer: %.4f ns/tick, overhead %.1f ns subtracted; %d calls x %d repeats, batch %d\n\n",
      g_ns_per_tick, g_overhead_ticks * g_ns_per_tick, o.queries, o.repeats, o.batch);

  for (Shape s : {Shape::circle, Shape::figure8, Shape::turn}) evaluate_state(o, s);
  for (Shape s : {Shape::circle, Shape::figure8, Shape::turn})
    warm_projection(o, s, false, 150, 400);
  for (Shape s : {Shape::circle, Shape::figure8}) warm_projection(o, s, true, 150, 400);
  for (int n : {1000, 10000, 100000})
    global_projection(o, Shape::circle, n, n == 10000 ? 20000 : 0);
  global_projection(o, Shape::figure8, 10000, 20000);
  feedback_linearization(o);
  controller_step(o, Shape::circle, manreg::TimeSource::clock, 0);
  controller_step(o, Shape::circle, manreg::TimeSource::projection, 300);
  controller_step(o, Shape::circle, manreg::TimeSource::projection, 300, true);
  controller_step(o, Shape::figure8, manreg::TimeSource::projection, 300);
#ifdef MANREG_BENCH_HAVE_SIMULATOR
  simulator_step(o, manreg::TimeSource::projection, 1000);
#endif
  print(o);
  return 0;
}
