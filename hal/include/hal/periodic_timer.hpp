// A periodic timer: the loop's pacing. WaitNext() blocks until the next
// period boundary (absolute deadlines, no drift) and says how late it woke.
// Backends: hal/posix (clock_nanosleep on CLOCK_MONOTONIC); on the MCU a
// hardware timer interrupt plays this role.
#pragma once

#include <cstdint>

namespace hal {

struct TimerTick {
  std::uint64_t deadline_us = 0;  // the period boundary this wake-up was for
  std::uint32_t late_us = 0;      // how far past it the loop woke
  bool overrun = false;           // woke more than one period late
  bool interrupted = false;       // a signal cut the wait short (the caller checks its flags)
};

class PeriodicTimer {
 public:
  virtual ~PeriodicTimer() = default;
  // Starts the schedule: the first deadline is one period from now. A wake-up
  // more than `max_late_periods` late re-anchors the schedule to now instead
  // of bursting through the missed periods: 1 for a control loop (a late
  // cycle must not be followed by back-to-back ones on stale feedback), more
  // for a plant emulator that should keep its simulated time.
  virtual void Start(std::uint32_t period_us, std::uint32_t max_late_periods) = 0;
  // Sleeps until the next deadline.
  virtual TimerTick WaitNext() = 0;
};

}  // namespace hal
