// MANREG_COLD marks construction-time and error paths in sources whose step code is compiled
// for speed: GCC's cold attribute optimises the function for size and moves it out of the
// hot text (the Cortex-M4F image's flash, embedded/README.md).
#pragma once

#if defined(__GNUC__)
#define MANREG_COLD __attribute__((cold))
#else
#define MANREG_COLD
#endif
