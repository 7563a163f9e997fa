// Heap use predicted before a model is built: what the memory budget sizes the tables with.
#pragma once

#include <cstddef>
#include "manreg/real.hpp"

namespace manreg {
inline namespace MANREG_ABI {

struct MemoryUse {
  std::size_t bytes = 0;   // asked from the allocator (operator new, and Eigen's malloc)
  std::size_t blocks = 0;  // allocations those bytes come in

  // With `overhead` bytes of allocator header and rounding per block (newlib's malloc: 8
  // header bytes, sizes rounded to 8; 16 covers it).
  std::size_t total(std::size_t overhead = 16) const noexcept { return bytes + blocks * overhead; }
  MemoryUse& operator+=(const MemoryUse& o) noexcept {
    bytes += o.bytes;
    blocks += o.blocks;
    return *this;
  }
};

// One allocation of n objects of `size` bytes each (none when n is 0).
constexpr MemoryUse memory_block(std::size_t n, std::size_t size) noexcept {
  return n == 0 ? MemoryUse{} : MemoryUse{n * size, 1};
}

}  // namespace MANREG_ABI
}  // namespace manreg
