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
  void Start(std::uint32_t period_us) override;
  TimerTick WaitNext() override;

 private:
  std::uint64_t period_ns_ = 1000000;
  std::uint64_t next_ns_ = 0;
};

}  // namespace hal
