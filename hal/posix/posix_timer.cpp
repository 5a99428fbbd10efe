#include "posix_timer.hpp"

#include <errno.h>
#include <time.h>

namespace hal {

std::uint64_t PosixMonotonicClock::NowNanos() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::uint64_t>(ts.tv_sec) * 1000000000ULL + static_cast<std::uint64_t>(ts.tv_nsec);
}

std::uint64_t PosixMonotonicClock::NowMicros() const { return NowNanos() / 1000U; }

void PosixPeriodicTimer::Start(std::uint32_t period_us) {
  period_ns_ = static_cast<std::uint64_t>(period_us == 0 ? 1U : period_us) * 1000U;
  next_ns_ = PosixMonotonicClock::NowNanos();
}

TimerTick PosixPeriodicTimer::WaitNext() {
  next_ns_ += period_ns_;
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(next_ns_ / 1000000000ULL);
  ts.tv_nsec = static_cast<long>(next_ns_ % 1000000000ULL);
  TimerTick tick;
  tick.deadline_us = next_ns_ / 1000U;
  if (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) tick.interrupted = true;
  const std::uint64_t now = PosixMonotonicClock::NowNanos();
  if (now > next_ns_) {
    const std::uint64_t late = now - next_ns_;
    tick.late_us = static_cast<std::uint32_t>(late / 1000U > 0xFFFFFFFFULL ? 0xFFFFFFFFULL : late / 1000U);
    tick.overrun = late > period_ns_;
    if (late > 10 * period_ns_) next_ns_ = now;  // far behind: re-anchor, do not burst
  }
  return tick;
}

}  // namespace hal
