// Shared helpers for the C++ tests: data location, random numbers, an allocation counter.
#pragma once

#include <cstdlib>
#include <random>
#include <string>

#include "manreg/types.hpp"

namespace manreg_test {

inline std::string data_dir() {
  if (const char* env = std::getenv("MANREG_DATA_DIR")) return env;
  return MANREG_DEFAULT_DATA_DIR;
}

inline std::mt19937_64& rng() {
  static std::mt19937_64 engine(20261213);
  return engine;
}

inline double uniform(double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(rng());
}

inline manreg::Vec3 uniform3(double lo, double hi) {
  return {uniform(lo, hi), uniform(lo, hi), uniform(lo, hi)};
}

// Number of global operator new calls so far (defined in test_allocation.cpp).
long allocation_count() noexcept;

}  // namespace manreg_test
