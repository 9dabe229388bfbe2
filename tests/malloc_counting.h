/// @file
/// Counts every heap allocation of a test binary: malloc, calloc and realloc are
/// replaced by counting wrappers around glibc's own, so that Eigen's and msgpack's
/// allocations (plain malloc) count as much as operator new (which calls malloc).
/// Include it in exactly one source file of a binary of its own.
#pragma once

#include <atomic>
#include <cstddef>

namespace phasecast::test {
inline std::atomic<long> g_allocations{0};
/// Allocations so far; read it around the code under test.
inline long allocations() { return g_allocations.load(std::memory_order_relaxed); }
}  // namespace phasecast::test

extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* malloc(std::size_t n) {
  phasecast::test::g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_malloc(n);
}
void* calloc(std::size_t n, std::size_t size) {
  phasecast::test::g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_calloc(n, size);
}
void* realloc(void* p, std::size_t n) {
  phasecast::test::g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_realloc(p, n);
}
}
