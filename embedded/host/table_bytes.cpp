// Heap bytes of a controller by projection table size (live after construction, and the peak
// during it), counted by a global operator new that records each block's size.
// usage: table_bytes FIGURE8_CSV
#include <cstdio>
#include <cstdlib>
#include <new>

#include "manreg/controller.hpp"

namespace {
std::size_t live = 0, peak = 0;
}

void* operator new(std::size_t size) {
  auto* p = static_cast<std::size_t*>(std::malloc(size + 16));
  if (!p) throw std::bad_alloc();
  *p = size;
  live += size;
  if (live > peak) peak = live;
  return reinterpret_cast<char*>(p) + 16;
}
void operator delete(void* p) noexcept {
  if (!p) return;
  auto* block = reinterpret_cast<std::size_t*>(static_cast<char*>(p) - 16);
  live -= *block;
  std::free(block);
}
void operator delete(void* p, std::size_t) noexcept { operator delete(p); }

int main(int argc, char** argv) {
  if (argc != 2) return 2;
  const manreg::Trajectory figure8 = manreg::Trajectory::from_crazyswarm_csv(argv[1]);
  const manreg::Trajectory circle = manreg::Trajectory::circle(manreg::Vec3(0, 0, -1), 0.5, 0.5);
  std::printf("%-8s %6s %10s %12s %14s\n", "case", "table", "live B", "peak B", "B/sample");
  for (const auto* c : {&figure8, &circle}) {
    long previous_live = -1, previous_n = 0;
    for (int n : {128, 256, 512, 1024, 2000}) {
      manreg::ControllerConfig config;
      config.projector.table_size = n;
      const std::size_t before = live;
      peak = live;
      manreg::Controller controller(*c, config);
      const long bytes = static_cast<long>(live - before);
      std::printf("%-8s %6d %10ld %12zu", c == &figure8 ? "figure8" : "circle", n, bytes,
                  peak - before);
      if (previous_live >= 0)
        std::printf(" %14.1f", double(bytes - previous_live) / double(n - previous_n));
      std::printf("\n");
      previous_live = bytes;
      previous_n = n;
    }
  }
  std::printf("sizeof(Controller) %zu B (host, 64-bit)\n", sizeof(manreg::Controller));
  return 0;
}
