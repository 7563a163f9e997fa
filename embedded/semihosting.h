// Semihosting and RAM accounting provided by startup.c.
#pragma once
#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif
void semihost_write0(const char* text);
void semihost_writec(char c);
void semihost_exit(int status) __attribute__((noreturn));
size_t heap_high_water(void);   // bytes, peak of _sbrk
size_t stack_high_water(void);  // bytes, deepest main stack use so far
#ifdef __cplusplus
}
#endif
