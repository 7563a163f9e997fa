// Shared helpers for the C++ tests: data location, random numbers, an allocation counter,
// the reduced model integrated by RK4, a Crazyswarm CSV's rows read independently.
#pragma once

#include <doctest/doctest.h>

#include <cctype>
#include <cstdlib>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "manreg/manreg.h"

#include "manreg/model.hpp"
#include "manreg/trajectory.hpp"
#include "manreg/types.hpp"
#include "manreg/vehicle.hpp"

namespace manreg_test {

inline std::string data_dir() {
  if (const char* env = std::getenv("MANREG_DATA_DIR")) return env;
  return MANREG_DEFAULT_DATA_DIR;
}

// The Crazyswarm2 figure8 (starts and ends at rest at one point), flown 1 m up (NED).
inline manreg::Trajectory crazyswarm_figure8() {
  return manreg::Trajectory::from_crazyswarm_csv(
      data_dir() + "/crazyswarm2__crazyflie_examples__crazyflie_examples__data__figure8.csv",
      manreg::Vec3(0, 0, -1));
}

// A Crazyswarm CSV's numeric rows (MANREG_CRAZYSWARM_ROW values each), read with strtod:
// independent of the library's parser.
inline std::vector<double> read_crazyswarm_rows(const std::string& path) {
  std::ifstream in(path);
  REQUIRE(in);
  std::vector<double> rows;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || !(std::isdigit(static_cast<unsigned char>(line[0])) || line[0] == '-'))
      continue;  // the header
    std::stringstream fields(line);
    std::string f;
    int n = 0;
    while (std::getline(fields, f, ',')) {
      if (f.empty()) continue;
      rows.push_back(std::strtod(f.c_str(), nullptr));
      ++n;
    }
    REQUIRE(n == MANREG_CRAZYSWARM_ROW);
  }
  return rows;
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

// One RK4 step of dt on the reduced model (paper eq. 1) with the command u held over it.
inline manreg::Vec7 rk4(const manreg::VehicleParams& v, const manreg::Vec7& x,
                        const manreg::Vec4& u, double dt) {
  using manreg::reduced_dynamics;
  const manreg::Vec7 k1 = reduced_dynamics(v, x, u);
  const manreg::Vec7 k2 = reduced_dynamics(v, x + 0.5 * dt * k1, u);
  const manreg::Vec7 k3 = reduced_dynamics(v, x + 0.5 * dt * k2, u);
  const manreg::Vec7 k4 = reduced_dynamics(v, x + dt * k3, u);
  return x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4);
}

// Number of global operator new calls so far (defined in test_allocation_counter.cpp).
long allocation_count() noexcept;
// Bytes asked from the global operator new and not yet deleted.
long live_bytes() noexcept;
long live_blocks() noexcept;  // and the blocks they are in

}  // namespace manreg_test
