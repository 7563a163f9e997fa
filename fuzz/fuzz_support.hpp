// Shared pieces of the libFuzzer targets: reading doubles (any bit pattern, so NaN, inf,
// subnormals and 1e308 all appear) and trajectories from the fuzzer's bytes, and the checks.
#pragma once

#include <fuzzer/FuzzedDataProvider.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <optional>
#include <stdexcept>
#include <vector>

#include "manreg/trajectory.hpp"
#include "manreg/types.hpp"

namespace manreg_fuzz {

// Aborts (a libFuzzer crash with the input saved) when an invariant fails.
#define MANREG_FUZZ_CHECK(cond)                                                          \
  do {                                                                                   \
    if (!(cond)) {                                                                       \
      std::fprintf(stderr, "invariant failed: %s (%s:%d)\n", #cond, __FILE__, __LINE__); \
      std::abort();                                                                      \
    }                                                                                    \
  } while (0)

// Half the draws are raw bit patterns, half are "interesting" values scaled by a power of 10.
inline double any_double(FuzzedDataProvider& in) {
  switch (in.ConsumeIntegralInRange<int>(0, 3)) {
    case 0: {
      std::uint64_t bits = in.ConsumeIntegral<std::uint64_t>();
      double x;
      std::memcpy(&x, &bits, sizeof x);
      return x;
    }
    case 1: {
      static const double special[] = {0.0,
                                       -0.0,
                                       1.0,
                                       -1.0,
                                       1e-300,
                                       1e300,
                                       -1e308,
                                       1e308,
                                       1e154,
                                       1e-9,
                                       3.141592653589793,
                                       9.81,
                                       INFINITY,
                                       -INFINITY,
                                       NAN};
      return special[in.ConsumeIntegralInRange<std::size_t>(0, std::size(special) - 1)];
    }
    default: {
      const double mantissa = in.ConsumeFloatingPointInRange<double>(-1.0, 1.0);
      const int exponent = in.ConsumeIntegralInRange<int>(-12, 12);
      return mantissa * std::pow(10.0, exponent);
    }
  }
}

// A plain-sized value: what a physical input usually is, with the odd extreme.
inline double moderate(FuzzedDataProvider& in, double scale) {
  if (in.ConsumeIntegralInRange<int>(0, 15) == 0) return any_double(in);
  return scale * in.ConsumeFloatingPointInRange<double>(-1.0, 1.0);
}

inline manreg::Vec3 vec3(FuzzedDataProvider& in, double scale) {
  return {moderate(in, scale), moderate(in, scale), moderate(in, scale)};
}

// Any of the trajectory factories with fuzzed arguments; nullopt when the factory refuses
// them (std::invalid_argument, the only exception a factory may throw).
inline std::optional<manreg::Trajectory> trajectory(FuzzedDataProvider& in) {
  using manreg::Trajectory;
  using manreg::Vec3;
  try {
    switch (in.ConsumeIntegralInRange<int>(0, 5)) {
      case 0:
        return Trajectory::circle(vec3(in, 5.0), moderate(in, 3.0), moderate(in, 3.0),
                                  moderate(in, 4.0), moderate(in, 4.0), in.ConsumeBool() ? 1 : -1);
      case 1:
        return Trajectory::line(vec3(in, 5.0), vec3(in, 5.0), moderate(in, 3.0), moderate(in, 4.0));
      case 2:
        return Trajectory::lemniscate(vec3(in, 5.0), moderate(in, 3.0), moderate(in, 3.0),
                                      moderate(in, 20.0), moderate(in, 4.0));
      case 3:
        return Trajectory::turn(vec3(in, 5.0), moderate(in, 4.0), moderate(in, 3.0),
                                moderate(in, 3.0), moderate(in, 10.0), moderate(in, 10.0),
                                moderate(in, 1.0), moderate(in, 3.0), moderate(in, 4.0));
      case 4: {
        const int pieces = in.ConsumeIntegralInRange<int>(1, 4);
        std::vector<double> durations, coefficients;
        for (int i = 0; i < pieces; ++i) {
          durations.push_back(moderate(in, 5.0));
          for (int k = 0; k < Trajectory::kChannels * Trajectory::kCoefficients; ++k)
            coefficients.push_back(in.ConsumeBool() ? 0.0 : moderate(in, 2.0));
        }
        return Trajectory::piecewise_polynomial(durations, coefficients, in.ConsumeBool());
      }
      default: {
        const int n = in.ConsumeIntegralInRange<int>(0, 12);
        std::vector<double> times, yaw;
        std::vector<Vec3> positions;
        double t = moderate(in, 10.0);
        for (int i = 0; i < n; ++i) {
          times.push_back(t);
          t += in.ConsumeBool() ? moderate(in, 1.0) : std::abs(moderate(in, 1.0));
          positions.push_back(vec3(in, 3.0));
          if (in.ConsumeBool()) yaw.push_back(moderate(in, 4.0));
        }
        if (yaw.size() != times.size()) yaw.clear();
        return Trajectory::from_samples(times, positions, yaw);
      }
    }
  } catch (const std::invalid_argument&) {
    return std::nullopt;
  }
}

// Every derivative of an accepted trajectory is finite (and within the stated bound) at tau.
inline void check_evaluation(const manreg::Trajectory& t, double tau) {
  manreg::FlatOutput f;
  t.evaluate(tau, f);
  const double bound = manreg::Trajectory::kMaxMagnitude;
  for (const manreg::Vec3* d : {&f.p, &f.v, &f.a, &f.j, &f.s}) {
    MANREG_FUZZ_CHECK(d->allFinite());
    MANREG_FUZZ_CHECK(d->cwiseAbs().maxCoeff() <= bound * (1.0 + 1e-9));
  }
  MANREG_FUZZ_CHECK(std::isfinite(f.yaw) && std::isfinite(f.yaw_rate) &&
                    std::isfinite(f.yaw_accel));
  manreg::StateJet jet;
  t.evaluate_state(tau, jet);
  MANREG_FUZZ_CHECK(jet.z.allFinite() && jet.dz.allFinite() && jet.ddz.allFinite());
}

}  // namespace manreg_fuzz
