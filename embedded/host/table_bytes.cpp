// Heap bytes of a controller by projection table size (live after construction, and the peak
// during it), counted by a global operator new that records each block's size, beside
// ManeuverModel::memory's prediction; then the tables ManeuverModel::plan_memory picks for a
// few budgets, with their spacing and the uniqueness tube they give.
// usage: table_bytes FIGURE8_CSV
#include <cstdio>
#include <cstdlib>
#include <new>

#include "manreg/controller.hpp"

namespace {
std::size_t live = 0, peak = 0, blocks = 0;
}

void* operator new(std::size_t size) {
  auto* p = static_cast<std::size_t*>(std::malloc(size + 16));
  if (!p) throw std::bad_alloc();
  *p = size;
  live += size;
  ++blocks;
  if (live > peak) peak = live;
  return reinterpret_cast<char*>(p) + 16;
}
void operator delete(void* p) noexcept {
  if (!p) return;
  auto* block = reinterpret_cast<std::size_t*>(static_cast<char*>(p) - 16);
  live -= *block;
  --blocks;
  std::free(block);
}
void operator delete(void* p, std::size_t) noexcept { operator delete(p); }

int main(int argc, char** argv) {
  if (argc != 2) return 2;
  const manreg::Trajectory figure8 = manreg::Trajectory::from_crazyswarm_csv(argv[1]);
  const manreg::Trajectory circle = manreg::Trajectory::circle(manreg::Vec3(0, 0, -1), 0.5, 0.5);
  std::printf("%-8s %6s %10s %8s %12s %10s %12s\n", "case", "table", "live B", "blocks", "peak B",
              "B/sample", "predicted B");
  for (const auto* c : {&figure8, &circle}) {
    long previous_live = -1, previous_n = 0;
    for (int n : {128, 256, 512, 1024, 2000}) {
      manreg::ControllerConfig config;
      config.projector.table_size = n;
      const std::size_t before = live, blocks_before = blocks;
      peak = live;
      manreg::Controller controller(*c, config);
      // P_full: Eigen's malloc, not operator new.
      const std::size_t P = static_cast<std::size_t>(controller.metric().P_full.size()) * 8;
      const long bytes = static_cast<long>(live - before + P);
      std::printf("%-8s %6d %10ld %8zu %12zu", c == &figure8 ? "figure8" : "circle", n, bytes,
                  blocks - blocks_before + 1, peak - before);
      if (previous_live >= 0)
        std::printf(" %10.1f", double(bytes - previous_live) / double(n - previous_n));
      else
        std::printf(" %10s", "");
      std::printf(" %12zu\n", manreg::ManeuverModel::memory(*c, config).bytes);
      previous_live = bytes;
      previous_n = n;
    }
  }
  std::printf("sizeof(Controller) %zu B (host, 64-bit)\n", sizeof(manreg::Controller));
  std::printf("%-8s %8s %6s %10s %9s %10s %12s %12s %10s\n", "plan", "budget", "table", "spacing s",
              "arc", "arc s", "predicted B", "counted B", "c_star");
  for (const auto* c : {&figure8, &circle})
    for (std::size_t budget : {8192u, 16384u, 24576u, 65536u}) {
      const manreg::ControllerConfig defaults;
      const manreg::MemoryPlan plan = manreg::ManeuverModel::plan_memory(*c, defaults, budget);
      std::printf("%-8s %8zu", c == &figure8 ? "figure8" : "circle", budget);
      if (!plan.fits) {
        std::printf(" does not fit (8 samples: %zu B)\n", plan.use.total());
        continue;
      }
      const std::size_t before = live, blocks_before = blocks;
      manreg::Controller controller(*c, plan.applied(defaults));
      const std::size_t P = static_cast<std::size_t>(controller.metric().P_full.size()) * 8;
      const std::size_t counted = live - before + P + 16 * (blocks - blocks_before + 1);
      std::printf(" %6d %10.4f %9d %10.4f %12zu %12zu %10.3g\n", plan.table_size,
                  plan.table_spacing, plan.arc_length_samples, plan.arc_length_spacing,
                  plan.use.total(), counted, controller.projector().uniqueness_tube().c_star);
    }
  std::printf(
      "(predicted and counted with 16 B per block for the allocator; c_star: the\n"
      " uniqueness tube, ||z - z_d||_P^2 below it has one minimizer)\n");
  return 0;
}
