// Cortex-M4F start-up without an OS: vector table, reset (FPU on, .data copied, .bss zeroed,
// static constructors), semihosting output and exit, a counting _sbrk and a stack high-water
// mark for the RAM report.
#include <stddef.h>
#include <stdint.h>

#include "semihosting.h"

extern uint32_t __data_start, __data_end, __data_load, __bss_start, __bss_end;
extern uint32_t __stack_top, __stack_bottom;
extern char __heap_start, __heap_limit;
extern void __libc_init_array(void);
extern int main(void);
extern void exit(int status) __attribute__((noreturn));

#define STACK_FILL 0xA5A5A5A5u

static char* heap_break = &__heap_start;
static size_t heap_peak;

// --- semihosting (ARM semihosting v2, bkpt 0xAB in Thumb state)

static int semihost(int op, const void* arg) {
  register int r0 __asm__("r0") = op;
  register const void* r1 __asm__("r1") = arg;
  __asm__ volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
  return r0;
}

void semihost_write0(const char* text) { semihost(0x04, text); }  // SYS_WRITE0
void semihost_writec(char c) { semihost(0x03, &c); }              // SYS_WRITEC

void semihost_exit(int status) {
  // SYS_EXIT_EXTENDED: {ADP_Stopped_ApplicationExit, status} gives QEMU's exit code.
  const uint32_t block[2] = {0x20026u, (uint32_t)status};
  semihost(0x20, block);
  for (;;) {
  }
}

// --- newlib hooks

void _exit(int status) { semihost_exit(status); }

int _write(int fd, const char* data, int length) {
  (void)fd;
  char chunk[65];
  int done = 0;
  while (done < length) {
    int n = length - done < 64 ? length - done : 64;
    for (int i = 0; i < n; ++i) chunk[i] = data[done + i];
    chunk[n] = '\0';
    semihost_write0(chunk);  // stops at an embedded NUL: text only
    done += n;
  }
  return length;
}

// The heap grows from the end of .bss to the bottom of the stack (stm32f405.ld).
void* _sbrk(ptrdiff_t increment) {
  if (increment > 0 && (size_t)(&__heap_limit - heap_break) < (size_t)increment) return (void*)-1;
  char* previous = heap_break;
  heap_break += increment;
  const size_t used = (size_t)(heap_break - &__heap_start);
  if (used > heap_peak) heap_peak = used;
  return previous;
}

size_t heap_high_water(void) { return heap_peak; }

size_t stack_high_water(void) {
  const uint32_t* p = &__stack_bottom;
  while (p < &__stack_top && *p == STACK_FILL) ++p;
  return (size_t)((const char*)&__stack_top - (const char*)p);
}

// --- vectors

static void fault(const char* what) {
  semihost_write0(what);
  semihost_exit(3);
}
void HardFault_Handler(void) { fault("HardFault\n"); }
void Default_Handler(void) { fault("unexpected interrupt\n"); }

void Reset_Handler(void) {
  // CPACR: full access to CP10 and CP11 (the FPU) before any float instruction.
  *(volatile uint32_t*)0xE000ED88u |= 0xFu << 20;
  __asm__ volatile("dsb\n isb" ::: "memory");
  for (uint32_t *src = &__data_load, *dst = &__data_start; dst < &__data_end;) *dst++ = *src++;
  for (uint32_t* dst = &__bss_start; dst < &__bss_end;) *dst++ = 0;
  // Paint the stack below the current frame for the high-water mark.
  uint32_t* sp;
  __asm__ volatile("mov %0, sp" : "=r"(sp));
  for (uint32_t* p = &__stack_bottom; p < sp - 16; ++p) *p = STACK_FILL;
  __libc_init_array();
  exit(main());  // atexit handlers and stdio flushed, then _exit
}

__attribute__((section(".isr_vector"), used)) static void (*const vectors[16])(void) = {
    (void (*)(void))(&__stack_top),
    Reset_Handler,
    Default_Handler,    // NMI
    HardFault_Handler,  // HardFault
    HardFault_Handler,  // MemManage
    HardFault_Handler,  // BusFault
    HardFault_Handler,  // UsageFault
    0,
    0,
    0,
    0,
    Default_Handler,  // SVCall
    Default_Handler,  // DebugMonitor
    0,
    Default_Handler,  // PendSV
    Default_Handler,  // SysTick
};
