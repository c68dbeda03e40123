// SPDX-License-Identifier: GPL-3.0-or-later
// Counts every heap allocation of the calling thread. A normal build replaces glibc's malloc
// family with counting forwards (glibc documents replacing malloc, free, calloc and realloc
// together; the aligned variants are replaced too so none escapes). Under AddressSanitizer
// (ICESTAB_SANITIZE), which owns malloc itself, the count comes from the sanitizer's own
// allocation hook instead, called for every allocation its allocator makes (malloc, calloc,
// realloc, the aligned variants, operator new).
#include "support/alloc_counter.hpp"

#include <cerrno>
#include <cstdlib>

namespace {
// Initial-exec TLS in the executable: reading it never allocates.
thread_local std::size_t g_allocations __attribute__((tls_model("initial-exec"))) = 0;
}  // namespace

namespace icestab::testing {
std::size_t AllocationCount() { return g_allocations; }
}  // namespace icestab::testing

#if defined(__SANITIZE_ADDRESS__)

extern "C" int __sanitizer_install_malloc_and_free_hooks(
    void (*malloc_hook)(const volatile void*, std::size_t),
    void (*free_hook)(const volatile void*));

namespace {
void CountAllocation(const volatile void*, std::size_t) { ++g_allocations; }
void IgnoreFree(const volatile void*) {}
// Installed before main (the tests' static objects allocate nothing that is counted).
[[maybe_unused]] const int g_hooks_installed =
    __sanitizer_install_malloc_and_free_hooks(CountAllocation, IgnoreFree);
}  // namespace

#else

extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);
void __libc_free(void*);
}

extern "C" {
void* malloc(std::size_t size) {
  ++g_allocations;
  return __libc_malloc(size);
}
void* calloc(std::size_t n, std::size_t size) {
  ++g_allocations;
  return __libc_calloc(n, size);
}
void* realloc(void* p, std::size_t size) {
  ++g_allocations;
  return __libc_realloc(p, size);
}
void free(void* p) { __libc_free(p); }
void* memalign(std::size_t align, std::size_t size) {
  ++g_allocations;
  return __libc_memalign(align, size);
}
void* aligned_alloc(std::size_t align, std::size_t size) {
  ++g_allocations;
  return __libc_memalign(align, size);
}
int posix_memalign(void** out, std::size_t align, std::size_t size) {
  ++g_allocations;
  void* p = __libc_memalign(align, size);
  if (p == nullptr) return ENOMEM;
  *out = p;
  return 0;
}
}

#endif  // __SANITIZE_ADDRESS__
