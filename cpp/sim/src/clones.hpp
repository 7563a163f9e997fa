// The physics step's hottest functions in two builds, chosen once at load time (GCC function
// multi-versioning, an ifunc): the baseline x86-64 one, and one for CPUs with AVX, whose
// three-operand VEX encoding drops most of the register copies that two-operand SSE2 needs
// (RK4's stages: about a quarter fewer instructions). AVX alone enables no fused multiply-add
// (that would be FMA), and both builds run the same IEEE operations in the same order: their
// results are bit-identical. Elsewhere (not GCC on x86-64 Linux, or MANREG_NO_CLONES): one build.
#pragma once

#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__) && \
    !defined(MANREG_NO_CLONES)
#define MANREG_AVX_CLONES __attribute__((target_clones("avx", "default")))
#else
#define MANREG_AVX_CLONES
#endif

// Every call inlined into the function (its clones too): GCC does not inline all of Eigen's
// small functions into the AVX build by itself.
#if defined(__GNUC__)
#define MANREG_FLATTEN __attribute__((flatten))
#else
#define MANREG_FLATTEN
#endif
