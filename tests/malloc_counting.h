/// @file
/// Counts every heap allocation of a test binary, so that Eigen's and msgpack's
/// allocations (plain malloc) count as much as operator new (which calls malloc).
/// Without a sanitizer, malloc, calloc and realloc are replaced by counting wrappers
/// around glibc's own; under AddressSanitizer, which owns the allocator, its malloc hook
/// counts instead. Include it in exactly one source file of a binary of its own.
#pragma once

#include <atomic>
#include <cstddef>

namespace phasecast::test {
inline std::atomic<long> g_allocations{0};
/// Allocations so far; read it around the code under test.
inline long allocations() { return g_allocations.load(std::memory_order_relaxed); }
}  // namespace phasecast::test

#if defined(__SANITIZE_ADDRESS__)
extern "C" int __sanitizer_install_malloc_and_free_hooks(
    void (*malloc_hook)(const volatile void*, std::size_t), void (*free_hook)(const volatile void*));
namespace phasecast::test {
/// Installs the counting hook (once); counting_works() calls it before anything is counted.
inline bool start_counting() {
  static const bool hooked = __sanitizer_install_malloc_and_free_hooks(
                                 [](const volatile void*, std::size_t) {
                                   g_allocations.fetch_add(1, std::memory_order_relaxed);
                                 },
                                 [](const volatile void*) {}) != 0;  // both hooks, or none is taken
  return hooked;
}
}  // namespace phasecast::test
#else
namespace phasecast::test {
inline bool start_counting() { return true; }  // the wrappers below count from the start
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
#endif

#include <vector>
namespace phasecast::test {
/// Starts counting and tells whether an allocation is seen (the counting is live: the
/// tests that use it are not checks that cannot fail). Call it before measuring.
inline bool counting_works() {
  if (!start_counting()) return false;
  const long before = allocations();
  auto* v = new std::vector<int>(1000, 7);
  const volatile int last = (*v)[999];  // the vector is used: its allocation stays
  delete v;
  return last == 7 && allocations() > before;
}
}  // namespace phasecast::test
