// A std::allocator whose blocks start on an Align-byte boundary on any heap (newlib's malloc
// gives 8), through the plain ::operator new (so allocation counters and replaced operator
// new see it): Align - 1 + sizeof(void*) extra bytes per block, the raw pointer stored just
// before the aligned one.
#pragma once

#include <cstddef>
#include <cstdint>
#include <new>
#include "manreg/real.hpp"

namespace manreg {
inline namespace MANREG_ABI {

template <class T, std::size_t Align>
struct AlignedAllocator {
  static_assert(Align >= alignof(T) && (Align & (Align - 1)) == 0, "a power of two");
  using value_type = T;
  template <class U>
  struct rebind {
    using other = AlignedAllocator<U, Align>;
  };

  AlignedAllocator() noexcept = default;
  template <class U>
  AlignedAllocator(const AlignedAllocator<U, Align>&) noexcept {}

  T* allocate(std::size_t n) {
    const std::size_t extra = Align - 1 + sizeof(void*);
    char* raw = static_cast<char*>(::operator new(n * sizeof(T) + extra));
    const std::uintptr_t start = reinterpret_cast<std::uintptr_t>(raw) + sizeof(void*);
    char* aligned = raw + ((start + Align - 1) & ~std::uintptr_t(Align - 1)) -
                    reinterpret_cast<std::uintptr_t>(raw);
    reinterpret_cast<void**>(aligned)[-1] = raw;
    return reinterpret_cast<T*>(aligned);
  }
  void deallocate(T* p, std::size_t) noexcept {
    if (p) ::operator delete(reinterpret_cast<void**>(p)[-1]);
  }

  template <class U>
  bool operator==(const AlignedAllocator<U, Align>&) const noexcept {
    return true;
  }
  template <class U>
  bool operator!=(const AlignedAllocator<U, Align>&) const noexcept {
    return false;
  }
};

}  // namespace MANREG_ABI
}  // namespace manreg
