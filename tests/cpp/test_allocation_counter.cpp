// A counting global operator new: tests take the count before and after a call to prove
// that the call did not allocate, and the live bytes to check the memory budget's sums.
// Each block carries its size in a 16-byte header (which keeps malloc's 16-byte alignment).
#include <atomic>
#include <cstdlib>
#include <new>

#include "test_support.hpp"

namespace {
std::atomic<long> g_allocations{0};
std::atomic<long> g_live_bytes{0};
std::atomic<long> g_live_blocks{0};
constexpr std::size_t kHeader = 16;

void* allocate(std::size_t size) noexcept {
  g_allocations.fetch_add(1);
  auto* p = static_cast<char*>(std::malloc(size + kHeader));
  if (!p) return nullptr;
  *reinterpret_cast<std::size_t*>(p) = size;
  g_live_bytes.fetch_add(static_cast<long>(size));
  g_live_blocks.fetch_add(1);
  return p + kHeader;
}

void release(void* p) noexcept {
  if (!p) return;
  char* block = static_cast<char*>(p) - kHeader;
  g_live_bytes.fetch_sub(static_cast<long>(*reinterpret_cast<std::size_t*>(block)));
  g_live_blocks.fetch_sub(1);
  std::free(block);
}
}  // namespace

long manreg_test::allocation_count() noexcept { return g_allocations.load(); }
long manreg_test::live_bytes() noexcept { return g_live_bytes.load(); }
long manreg_test::live_blocks() noexcept { return g_live_blocks.load(); }

void* operator new(std::size_t size) {
  if (void* p = allocate(size)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) {
  if (void* p = allocate(size)) return p;
  throw std::bad_alloc();
}
void* operator new(std::size_t size, const std::nothrow_t&) noexcept { return allocate(size); }
void* operator new[](std::size_t size, const std::nothrow_t&) noexcept { return allocate(size); }
void operator delete(void* p) noexcept { release(p); }
void operator delete[](void* p) noexcept { release(p); }
void operator delete(void* p, std::size_t) noexcept { release(p); }
void operator delete[](void* p, std::size_t) noexcept { release(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { release(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { release(p); }
