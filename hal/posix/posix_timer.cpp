#include "posix_timer.hpp"

#include <errno.h>
#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <time.h>

#include <cstdio>
#include <cstring>

namespace hal {

std::uint64_t PosixMonotonicClock::NowNanos() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::uint64_t>(ts.tv_sec) * 1000000000ULL + static_cast<std::uint64_t>(ts.tv_nsec);
}

std::uint64_t PosixMonotonicClock::NowMicros() const { return NowNanos() / 1000U; }

void PosixPeriodicTimer::Start(std::uint32_t period_us, std::uint32_t max_late_periods) {
  period_ns_ = static_cast<std::uint64_t>(period_us == 0 ? 1U : period_us) * 1000U;
  max_late_ns_ = period_ns_ * (max_late_periods == 0 ? 1U : max_late_periods);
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
    if (late > max_late_ns_) next_ns_ = now;  // behind: re-anchor, do not burst
  }
  return tick;
}

bool EnterRealtime(const char* who, int priority, bool lock_memory) {
  bool ok = true;
  if (lock_memory) {
#if defined(AGAT_SANITIZE)
    std::fprintf(stderr, "%s: warning: sanitizer build: no mlockall\n", who);
    ok = false;
#else
    if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0) {
      std::fprintf(stderr, "%s: warning: mlockall failed (%s): page faults may delay the loop\n", who,
                   std::strerror(errno));
      ok = false;
    }
#endif
  }
  sched_param sp{};
  sp.sched_priority = priority;
  if (pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) != 0) {
    std::fprintf(stderr, "%s: warning: SCHED_FIFO priority %d not permitted: running at normal priority\n", who,
                 priority);
    ok = false;
  }
  return ok;
}

}  // namespace hal
