// The control steps the embedded test image runs, shared by the host reference build
// (host_cases) and the Cortex-M4F image (main.cpp) so both run exactly the same code.
#pragma once

#include <cstdint>

namespace manreg_embedded {

struct Hooks {
  void (*emit)(const char* line);                                // one output line, with its '\n'
  std::uint32_t (*counter_start)() = nullptr;                    // target only: cycle-counter reads
  std::uint32_t (*counter_stop)(std::uint32_t start) = nullptr;  // elapsed counts
  void (*after_setup)(const char* case_name) = nullptr;          // target only: heap report
  void (*after_steps)(const char* case_name) = nullptr;  // target only: allocations in steps
};

// Runs the circle (C++ API) and the Crazyswarm figure8 (C API) over the scripted states;
// per step a line "step <case> <k> <tau> <thrust> <roll> <pitch> <yaw_rate> <status>" with
// the doubles as 16 hex digits of their bits, and "count <case> <k> <n>" with a counter.
// Returns 0, or 1 when a controller could not be made.
int run_cases(const Hooks& hooks);

}  // namespace manreg_embedded
