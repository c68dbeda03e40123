// SPDX-License-Identifier: GPL-3.0-or-later
// Replaces glibc's malloc family with counting forwards (glibc documents replacing malloc,
// free, calloc and realloc together; the aligned variants are replaced too so none escapes).
#include "support/alloc_counter.hpp"

#include <cerrno>
#include <cstdlib>

extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);
void __libc_free(void*);
}

namespace {
// Initial-exec TLS in the executable: reading it never allocates.
thread_local std::size_t g_allocations __attribute__((tls_model("initial-exec"))) = 0;
}  // namespace

namespace icestab::testing {
std::size_t AllocationCount() { return g_allocations; }
}  // namespace icestab::testing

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
