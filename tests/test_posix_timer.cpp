// The POSIX periodic timer's schedule: absolute deadlines exactly one period
// apart (no drift), and a wake-up never before its deadline. No timing
// thresholds: the machine may be loaded.
#include <catch2/catch.hpp>

#include "posix_timer.hpp"

TEST_CASE("the periodic timer keeps absolute deadlines one period apart", "[hal][timer]") {
  hal::PosixPeriodicTimer timer;
  const std::uint32_t period_us = 500;
  const std::uint64_t t0 = hal::PosixMonotonicClock().NowMicros();
  timer.Start(period_us, 10);
  hal::TimerTick prev = timer.WaitNext();
  CHECK(prev.deadline_us >= t0);
  for (int i = 0; i < 40; ++i) {
    const hal::TimerTick tick = timer.WaitNext();
    const std::uint64_t now = hal::PosixMonotonicClock().NowMicros();
    CHECK(now + 1 >= tick.deadline_us);  // never woke early (1 us of rounding)
    // One period later, unless the previous wake-up was so late that the
    // schedule was re-anchored (more than 10 periods behind).
    if (prev.late_us <= 10 * period_us) CHECK(tick.deadline_us - prev.deadline_us == period_us);
    if (tick.late_us > period_us) CHECK(tick.overrun);
    if (tick.late_us < period_us) CHECK_FALSE(tick.overrun);
    prev = tick;
  }
}
