// POSIX backends of the clock and the periodic timer: CLOCK_MONOTONIC and
// clock_nanosleep(TIMER_ABSTIME). Real-time safe (no allocation, one
// syscall per call).
#pragma once

#include <cstdint>

#include "hal/can_port.hpp"
#include "hal/periodic_timer.hpp"

namespace hal {

class PosixMonotonicClock final : public MonotonicClock {
 public:
  std::uint64_t NowMicros() const override;
  static std::uint64_t NowNanos();
};

class PosixPeriodicTimer final : public PeriodicTimer {
 public:
  void Start(std::uint32_t period_us, std::uint32_t max_late_periods) override;
  TimerTick WaitNext() override;

 private:
  std::uint64_t period_ns_ = 1000000;
  std::uint64_t next_ns_ = 0;
  std::uint64_t max_late_ns_ = 10000000;
};

// Best-effort real-time setup of the calling thread: mlockall (not in
// sanitizer builds, whose shadow memory cannot be locked) and SCHED_FIFO at
// `priority`. Prints a warning naming `who` for what was not permitted.
// Returns true when both took effect. Call at start-up, not in the loop.
bool EnterRealtime(const char* who, int priority, bool lock_memory);

}  // namespace hal
