// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file Counts heap allocations on the calling thread, so a test can prove a hot path
/// allocates nothing. The test binary replaces glibc's malloc family (malloc, calloc, realloc,
/// aligned_alloc, posix_memalign, memalign) with counting forwards to glibc's own, so every
/// allocation is seen: operator new, std:: containers and Eigen's aligned_malloc alike
/// (EIGEN_RUNTIME_NO_MALLOC alone checks only in debug builds and only Eigen's own). Under
/// AddressSanitizer (ICESTAB_SANITIZE) the sanitizer's allocation hook counts instead.

#include <cstddef>

namespace icestab::testing {

/// Number of allocations made by this thread since the program started.
std::size_t AllocationCount();

/// Counts the allocations made by this thread during its lifetime.
class AllocationScope {
 public:
  AllocationScope() : start_(AllocationCount()) {}
  std::size_t count() const { return AllocationCount() - start_; }

 private:
  std::size_t start_;
};

}  // namespace icestab::testing
