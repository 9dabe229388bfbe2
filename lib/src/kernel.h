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

namespace phasecast::detail {

/// sum_i a_i b_i over n values in interleaved partial sums (one AVX2 register's worth:
/// 4 doubles, 8 floats), added pairwise in a fixed order at the end: the compiler
/// vectorises it without the reassociation of -ffast-math, so the per-frame reductions
/// run at the kernels' width. (Inlined into each kernel, so that it is compiled for the
/// kernel's target.)
template <typename T>
[[gnu::always_inline]] inline T lanes_dot(const T* __restrict a, const T* __restrict b, int n) {
  constexpr int kLanes = 32 / sizeof(T);
  T acc[kLanes] = {};
  int i = 0;
  for (; i + kLanes <= n; i += kLanes)
    for (int l = 0; l < kLanes; ++l) acc[l] += a[i + l] * b[i + l];
  for (int l = 0; i + l < n; ++l) acc[l] += a[i + l] * b[i + l];
  for (int width = kLanes / 2; width > 0; width /= 2)
    for (int l = 0; l < width; ++l) acc[l] += acc[l + width];
  return acc[0];
}

/// out = M w for an n x J column-major M (one pass per column, vectorised over the rows).
[[gnu::always_inline]] inline void columns_times(const double* __restrict M, const double* __restrict w, int n, int J,
                                                 double* __restrict out) {
  for (int i = 0; i < n; ++i) out[i] = 0.0;
  for (int j = 0; j < J; ++j) {
    const double* __restrict m = M + static_cast<long>(j) * n;
    for (int i = 0; i < n; ++i) out[i] += m[i] * w[j];
  }
}

}  // namespace phasecast::detail
