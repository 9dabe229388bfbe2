// Internal: how the per-frame hot loops are compiled.
#pragma once

// Portable x86-64 binaries still use AVX2/FMA on CPUs that have them: GCC emits a
// default and an x86-64-v3 version of a function so marked and picks one at load time
// (ifunc). Most of the per-frame cost is in the few loops that carry it. Builds for a
// chosen -march (PHASECAST_ARCH) already have the wide instructions and skip it.
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && !defined(__AVX2__) && defined(__linux__)
#define PHASECAST_HOT_KERNEL __attribute__((target_clones("arch=x86-64-v3", "default")))
#else
#define PHASECAST_HOT_KERNEL
#endif
