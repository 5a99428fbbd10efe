// Allocation counting for tests that check "nothing allocates inside the
// node": a switch that the test turns on around each call into the node, and
// the count of allocations made while it is on. Counts every allocation once:
// operator new under the sanitizers (which own malloc), malloc otherwise
// (operator new's own malloc included). Pulls in the counting allocator
// (firmware/linux/counting_allocator.hpp), so include it in exactly one
// translation unit of a test program.
#pragma once

#include <atomic>

namespace agat_test {
inline std::atomic<bool> g_counting{false};
inline std::atomic<long> g_allocs{0};
}  // namespace agat_test

void AgatCountAllocation(bool from_operator_new) {
#if defined(AGAT_SANITIZE)
  const bool count = from_operator_new;
#else
  const bool count = !from_operator_new;
#endif
  if (count && agat_test::g_counting.load(std::memory_order_relaxed)) agat_test::g_allocs.fetch_add(1);
}
#include "counting_allocator.hpp"
