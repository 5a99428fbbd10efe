// Allocation counting for host programs and tests (no-allocation checks):
// replaces the global operator new/delete and, outside sanitizer builds, the
// glibc malloc family, and calls the includer's
//     void AgatCountAllocation(bool from_operator_new);
// on every allocation (operator new's malloc is reported a second time, with
// false). Include in exactly one translation unit of a program, after
// declaring nothing else; define AGAT_SANITIZE in sanitizer builds (the
// sanitizer owns malloc there, and only operator new is counted).
#pragma once

#include <cstddef>
#include <cstdlib>
#include <new>

void AgatCountAllocation(bool from_operator_new);

void* operator new(std::size_t n) {
  AgatCountAllocation(true);
  void* p = std::malloc(n == 0 ? 1 : n);
  if (p == nullptr) throw std::bad_alloc();
  return p;
}
void* operator new[](std::size_t n) { return operator new(n); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  AgatCountAllocation(true);
  return std::malloc(n == 0 ? 1 : n);
}
void* operator new[](std::size_t n, const std::nothrow_t& t) noexcept { return operator new(n, t); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

#if !defined(AGAT_SANITIZE)
extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void __libc_free(void*);
void* malloc(std::size_t n) {
  AgatCountAllocation(false);
  return __libc_malloc(n);
}
void* calloc(std::size_t a, std::size_t b) {
  AgatCountAllocation(false);
  return __libc_calloc(a, b);
}
void* realloc(void* p, std::size_t n) {
  AgatCountAllocation(false);
  return __libc_realloc(p, n);
}
void free(void* p) { __libc_free(p); }
}
#endif
