// The Cortex-M4F test image: the scripted control steps of cases.cpp, printed over
// semihosting, with per-step counts of SysTick (the processor clock; under QEMU with
// -icount it advances with the instructions executed) and the heap and stack use.
#include <malloc.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <initializer_list>
#include <new>

#include "cases.hpp"
#include "manreg/controller.hpp"
#include "semihosting.h"

// Global operator new: newlib's malloc (8-byte blocks; the projector's table aligns itself)
// and an allocation count. Out of memory stops the image.
static unsigned long allocation_count = 0;

void* operator new(std::size_t size) {
  void* p = std::malloc(size ? size : 1);
  if (!p) {
    semihost_write0("out of memory\n");
    semihost_exit(3);
  }
  ++allocation_count;
  return p;
}
void* operator new[](std::size_t size) { return operator new(size); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

namespace {

unsigned long allocations_at_setup = 0;

volatile std::uint32_t* const kSystCsr = reinterpret_cast<volatile std::uint32_t*>(0xE000E010u);
volatile std::uint32_t* const kSystRvr = reinterpret_cast<volatile std::uint32_t*>(0xE000E014u);
volatile std::uint32_t* const kSystCvr = reinterpret_cast<volatile std::uint32_t*>(0xE000E018u);
constexpr std::uint32_t kSysTickMask = 0xFFFFFFu;  // 24-bit down-counter

void systick_start() {
  *kSystRvr = kSysTickMask;
  *kSystCvr = 0;
  *kSystCsr = 0x5;  // enable, processor clock, no interrupt
}

std::uint32_t counter_start() { return *kSystCvr; }
std::uint32_t counter_stop(std::uint32_t start) { return (start - *kSystCvr) & kSysTickMask; }

// A loop of a known instruction count (2 per iteration: subs, bne) for the calibration.
__attribute__((noinline)) void known_loop(std::uint32_t iterations) {
  __asm__ volatile(
      "1: subs %0, %0, #1\n"
      "   bne 1b\n"
      : "+r"(iterations)::"cc");
}

void print_line(const char* line) { semihost_write0(line); }

void report_heap(const char* case_name) {
  const struct mallinfo info = mallinfo();
  std::printf("heap %s in_use %u peak_sbrk %u\n", case_name, static_cast<unsigned>(info.uordblks),
              static_cast<unsigned>(heap_high_water()));
  std::fflush(stdout);
  allocations_at_setup = allocation_count;
}

void report_step_allocations(const char* case_name) {
  std::printf("allocations %s steps %lu\n", case_name, allocation_count - allocations_at_setup);
  std::fflush(stdout);
}

}  // namespace

#if defined(__cpp_exceptions)
// An exception that escapes (a bad configuration) is printed before the image stops.
[[noreturn]] void on_terminate() {
  semihost_write0("terminate: ");
  try {
    if (std::exception_ptr e = std::current_exception()) std::rethrow_exception(e);
    semihost_write0("no exception");
  } catch (const std::exception& e) {
    semihost_write0(e.what());
  } catch (...) {
    semihost_write0("unknown exception");
  }
  semihost_write0("\n");
  semihost_exit(2);
}
#endif

int main() {
#if defined(__cpp_exceptions)
  std::set_terminate(on_terminate);
#endif
  systick_start();
  for (std::uint32_t n : {1000u, 100000u}) {
    const std::uint32_t start = counter_start();
    known_loop(n);
    std::printf("calibration %u %u\n", static_cast<unsigned>(2 * n),
                static_cast<unsigned>(counter_stop(start)));
  }
  std::fflush(stdout);
  manreg_embedded::Hooks hooks;
  hooks.emit = print_line;
  hooks.counter_start = counter_start;
  hooks.counter_stop = counter_stop;
  hooks.after_setup = report_heap;
  hooks.after_steps = report_step_allocations;
  std::printf("sizeof Controller %u\n", static_cast<unsigned>(sizeof(manreg::Controller)));
  report_heap("start");
  const int status = manreg_embedded::run_cases(hooks);
  report_heap("end");
  std::printf("stack peak %u\n", static_cast<unsigned>(stack_high_water()));
  std::printf("done %d\n", status);
  return status;
}
