// agat-fw: the Linux build of the firmware. The same firmware node and
// control step as the simulator's SIL, over a SocketCAN interface:
//
//   agat-fw --can vcan0 --config SCENARIO.yaml [--lockstep] [--log DIR]
//
// Real time: a loop paced by hal::PosixPeriodicTimer (CLOCK_MONOTONIC,
// clock_nanosleep(TIMER_ABSTIME)) at the scenario's rate; SCHED_FIFO and mlockall when permitted (a warning
// when not). Each cycle: drain the received frames into the node, run one
// node cycle, send its frames, push the cycle's record into a lock-free ring
// that a second thread writes to DIR/fw_log.csv. Wake-up lateness is kept in
// a fixed histogram: p50 / p99 / max are printed at the end, with overruns
// (a cycle that woke more than one period late).
// Lockstep: no sleeping; after sending, wait for a fresh reply from every
// drive (agat-plant --lockstep steps its plant once per command cycle).
//
// SIGINT / SIGTERM: the node stops safely (safe stop: braking, zero torque,
// exit motor mode), the log is flushed, exit status 0. Exit status: 0 run
// completed and disarmed; 1 bad arguments, scenario or CAN interface
// (nothing was sent); 3 the supervisor latched a fault (after its safe
// stop); 4 the control loop allocated.
//
// Allocation check: operator new and the malloc family are counted while
// the loop runs, on the loop's thread only (the log thread may allocate).
#include <CLI/CLI.hpp>

#include <errno.h>
#include <signal.h>
#include <time.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <new>
#include <string>
#include <thread>
#include <vector>

#include "fw/firmware_node.hpp"
#include "sim/control_setup.hpp"
#include "sim/outputs.hpp"
#include "sim/scenario.hpp"
#include "sim/sil.hpp"
#include "posix_timer.hpp"
#include "socketcan_port.hpp"
#include "spsc_ring.hpp"

// ---- allocation counting on the loop's thread ----
namespace {
thread_local bool t_counting = false;
std::atomic<long> g_loop_allocs{0};
}  // namespace
void AgatCountAllocation(bool from_operator_new) {
  // operator new's own malloc is counted once, as the operator new.
  if (t_counting && !from_operator_new) g_loop_allocs.fetch_add(1, std::memory_order_relaxed);
#if defined(AGAT_SANITIZE)
  if (t_counting && from_operator_new) g_loop_allocs.fetch_add(1, std::memory_order_relaxed);
#endif
}
#include "counting_allocator.hpp"

namespace {

volatile sig_atomic_t g_signal = 0;
void OnSignal(int sig) { g_signal = sig; }

struct Options {
  std::string can;
  std::string config;
  bool lockstep = false;
  std::string log_dir;
  double duration_s = 0.0;  // 0: the scenario's
  int priority = 80;
  int lockstep_wait_ms = 200;
};

// Wake-up lateness, 1 us bins up to 20 ms, then one overflow bin.
class LatenessHistogram {
 public:
  static constexpr int kBins = 20000;
  void Add(long late_us) {
    if (late_us < 0) late_us = 0;
    ++count_;
    if (late_us > max_us_) max_us_ = late_us;
    ++bins_[static_cast<std::size_t>(late_us < kBins ? late_us : kBins)];
  }
  long Percentile(double p) const {
    if (count_ == 0) return 0;
    const auto want = static_cast<std::uint64_t>(std::ceil(p * static_cast<double>(count_)));
    std::uint64_t seen = 0;
    for (int i = 0; i <= kBins; ++i) {
      seen += bins_[static_cast<std::size_t>(i)];
      if (seen >= want) return i;
    }
    return kBins;
  }
  long max_us() const { return max_us_; }
  std::uint64_t count() const { return count_; }

 private:
  std::array<std::uint64_t, kBins + 1> bins_{};
  std::uint64_t count_ = 0;
  long max_us_ = 0;
};

std::uint64_t NowNs() { return hal::PosixMonotonicClock::NowNanos(); }

std::string JoinColumns(const std::vector<std::string>& c) {
  std::string s;
  for (std::size_t i = 0; i < c.size(); ++i) s += (i ? "," : "") + c[i];
  return s;
}

template <int N, int L>
struct LogItem {
  fw::CycleRecord<double, N, L> rec;
  double late_us = 0.0;
};

struct LoopStats {
  std::uint64_t cycles = 0;
  std::uint64_t overruns = 0;
  std::uint64_t tx_full = 0;
  std::uint64_t bus_errors = 0;
  std::uint64_t bus_off = 0;
  std::uint64_t lockstep_timeouts = 0;
};

template <int N, int L>
int RunTyped(const Options& o, const sim::Scenario& s) {
  using Node = fw::FirmwareNode<double, N, L>;
  fw::ControlStep<double, N, L> control;
  fw::ErrorCode code = sim::InitControlStep<N, L>(s, &control);
  if (code != fw::ErrorCode::kOk) {
    throw std::runtime_error(o.config + ": the control step refused the scenario: " + fw::ErrorName(code));
  }
  fw::NodeTiming<double> timing = sim::NodeTimingOf(s);
  if (o.duration_s > 0.0) timing.run_steps = std::llround(o.duration_s * s.rate_hz);
  auto node = std::make_unique<Node>();
  code = node->Init(control, fw::MitDriveConfig<double, N>{}, timing, sim::SupervisorConfigOf(s), s.supervisor);
  if (code != fw::ErrorCode::kOk) {
    throw std::runtime_error(o.config + ": the firmware node refused the scenario: " + fw::ErrorName(code));
  }
  hal::SocketCanPort port;
  const std::uint32_t master = node->drives().config().master_id;
  char error[256];
  if (!port.Open(o.can.c_str(), &master, 1, error, sizeof error)) throw std::runtime_error(error);

  // The log: staged, written by a second thread from a lock-free ring.
  std::unique_ptr<sim::StagingDir> stage;
  std::FILE* log = nullptr;
  if (!o.log_dir.empty()) {
    stage = std::make_unique<sim::StagingDir>(o.log_dir);
    log = std::fopen(stage->File("fw_log.csv").c_str(), "w");
    if (log == nullptr) throw std::runtime_error(o.log_dir + ": cannot write fw_log.csv");
    std::fprintf(log, "%s\n", JoinColumns(sim::FwLogColumns(N, s.passive)).c_str());
  }
  using Ring = fwlinux::SpscRing<LogItem<N, L>, 8192>;
  auto ring = std::make_unique<Ring>();
  {  // touch every slot before the real-time phase (and before the log thread exists)
    LogItem<N, L> item;
    for (std::size_t i = 0; i < 8192; ++i) {
      ring->Push(item);
      ring->Pop(&item);
    }
  }
  std::atomic<bool> loop_done{false};
  std::thread writer([&] {
    LogItem<N, L> item;
    while (true) {
      bool any = false;
      while (ring->Pop(&item)) {
        any = true;
        if (log != nullptr) std::fprintf(log, "%s\n", sim::FwLogLine<N, L>(item.rec, item.late_us).c_str());
      }
      if (!any) {
        if (loop_done.load()) break;
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
      }
    }
  });

  // Real-time setup (best effort, said aloud).
  const bool rt_ok = o.lockstep ? false : hal::EnterRealtime("agat-fw", o.priority, true);
  const auto period_ns = static_cast<std::uint64_t>(std::llround(1e9 / s.rate_hz));
  std::fprintf(stderr, "agat-fw: %s on %s, %d drives, %g Hz, %s%s, %lld steps\n", s.name.c_str(), o.can.c_str(), N,
               s.rate_hz, o.lockstep ? "lockstep" : "real time",
               o.lockstep ? "" : (rt_ok ? " (SCHED_FIFO, mlockall)" : " (not real-time scheduled)"),
               static_cast<long long>(timing.run_steps + 1));

  // Warm-up before the real-time phase: run a scratch copy of the node
  // through arming and 200 running periods on synthetic replies, format its
  // log lines, so that the loop's first periods do not pay for first-touch
  // page faults (no mlockall under the sanitizers) or, in an emulator, for
  // translating code never run before.
  {
    auto scratch = std::make_unique<Node>(*node);
    const auto& pr = scratch->drives().config().profile;
    typename Node::Frames wf{};
    scratch->Start();
    std::string sink;
    for (int c = 0; c < 200; ++c) {
      for (int j = 0; j < N; ++j) {
        scratch->Receive(fw::mit::EncodeReply(scratch->drives().config().master_id,
                                              scratch->drives().MotorId(j), 0.01 * c, 0.1, 0.0, pr));
      }
      scratch->Report(fw::BusReport{});
      scratch->Cycle(&wf);
      sink = sim::FwLogLine<N, L>(scratch->record(), 0.0);
    }
  }
  auto hist = std::make_unique<LatenessHistogram>();
  LoopStats st;
  typename Node::Frames out{};
  bool stop_forwarded = false;
  std::uint32_t tx_full_last = 0;
  node->Start();
  // ---- the control loop: no allocation from here ----
  t_counting = true;
  hal::PosixPeriodicTimer timer;
  timer.Start(static_cast<std::uint32_t>(period_ns / 1000U), 1);  // late: skip, never burst
  while (true) {
    double late_us = 0.0;
    if (!o.lockstep) {
      hal::TimerTick tick = timer.WaitNext();
      while (tick.interrupted && g_signal == 0) tick = timer.WaitNext();  // a stray signal: keep the period
      late_us = static_cast<double>(tick.late_us);
      hist->Add(static_cast<long>(tick.late_us));
      if (tick.overrun) ++st.overruns;
    }
    if (g_signal != 0 && !stop_forwarded) {
      node->RequestStop();
      stop_forwarded = true;
    }
    fw::CanFrame f;
    fw::BusReport report;
    report.overrun = late_us * 1000.0 > static_cast<double>(period_ns);
    report.tx_full = tx_full_last;
    for (int guard = 0; guard < 256; ++guard) {  // bounded: at most 256 frames per cycle
      const hal::CanStatus r = port.Receive(&f);
      if (r == hal::CanStatus::kWouldBlock) break;
      if (r == hal::CanStatus::kOk) {
        node->Receive(f);
      } else if (r == hal::CanStatus::kBusOff) {
        ++st.bus_off;
        report.bus_off = true;
      } else {
        ++st.bus_errors;
        ++report.bus_errors;
      }
    }
    node->Report(report);
    const int n = node->Cycle(&out);
    tx_full_last = 0;
    for (int i = 0; i < n; ++i) {
      if (port.Send(out[static_cast<std::size_t>(i)]) != hal::CanStatus::kOk) {
        ++st.tx_full;
        ++tx_full_last;
      }
    }
    ++st.cycles;
    ring->Push(LogItem<N, L>{node->record(), late_us});
    if (node->Finished()) break;
    if (o.lockstep && n > 0) {
      // Wait for every drive's reply to what was just sent.
      const std::uint64_t deadline = NowNs() + static_cast<std::uint64_t>(o.lockstep_wait_ms) * 1000000ULL;
      while (!node->drives().AllFresh() && g_signal == 0) {
        const std::uint64_t now = NowNs();
        if (now >= deadline) {
          ++st.lockstep_timeouts;
          break;
        }
        if (!port.WaitReadable(static_cast<int>((deadline - now) / 1000U))) continue;
        for (int guard = 0; guard < 256; ++guard) {
          if (port.Receive(&f) != hal::CanStatus::kOk) break;
          node->Receive(f);
        }
      }
    }
  }
  t_counting = false;
  // ---- end of the control loop ----
  loop_done.store(true);
  writer.join();
  bool log_ok = true;
  if (log != nullptr) log_ok = std::fclose(log) == 0;

  const long allocs = g_loop_allocs.load();
  const auto& rx = node->drives().counters();
  const auto& cc = port.counters();
  char stats[1400];
  std::snprintf(stats, sizeof stats,
                "{\"scenario\": \"%s\", \"mode\": \"%s\", \"rate_hz\": %g, \"cycles\": %llu, \"node_state\": "
                "\"%s\", \"fault_code\": %d, \"fault_name\": \"%s\", \"fault_k\": %lld, \"fault_joint\": %d, "
                "\"fault_value\": %.9g, \"fault_threshold\": %.9g, \"signal\": %d, \"overruns\": %llu, "
                "\"late_us_p50\": %ld, \"late_us_p99\": %ld, \"late_us_max\": %ld, \"realtime_sched\": %s, "
                "\"rx_feedback\": %u, \"rx_foreign_id\": %u, \"rx_wrong_length\": %u, \"rx_unknown_motor\": %u, "
                "\"tx_full\": %llu, \"bus_errors\": %llu, \"bus_off\": %llu, \"error_frames\": %llu, "
                "\"lockstep_timeouts\": %llu, \"log_dropped\": %llu, \"loop_allocations\": %ld}\n",
                s.name.c_str(), o.lockstep ? "lockstep" : "realtime", s.rate_hz,
                static_cast<unsigned long long>(st.cycles), fw::NodeStateName(node->state()),
                static_cast<int>(node->fault().code), fw::FaultName(node->fault().code),
                static_cast<long long>(node->fault().k), node->fault().joint, node->fault().value,
                node->fault().threshold, static_cast<int>(g_signal),
                static_cast<unsigned long long>(st.overruns), hist->Percentile(0.50), hist->Percentile(0.99),
                hist->max_us(), rt_ok ? "true" : "false", rx.feedback, rx.foreign_id, rx.wrong_length,
                rx.unknown_motor, static_cast<unsigned long long>(st.tx_full),
                static_cast<unsigned long long>(st.bus_errors), static_cast<unsigned long long>(st.bus_off),
                static_cast<unsigned long long>(cc.error_frames),
                static_cast<unsigned long long>(st.lockstep_timeouts),
                static_cast<unsigned long long>(ring->dropped()), allocs);
  std::fprintf(stderr,
               "agat-fw: %s after %llu cycles (%s)%s\n"
               "agat-fw: wake-up lateness p50 %ld us, p99 %ld us, max %ld us; overruns %llu\n"
               "agat-fw: replies used %u; ignored: foreign id %u, wrong length %u, unknown motor %u; "
               "send failures %llu; log records dropped %llu; allocations in the loop %ld\n",
               fw::NodeStateName(node->state()), static_cast<unsigned long long>(st.cycles),
               fw::FaultName(node->fault().code), g_signal != 0 ? ", stopped by a signal" : "", hist->Percentile(0.50),
               hist->Percentile(0.99), hist->max_us(), static_cast<unsigned long long>(st.overruns), rx.feedback,
               rx.foreign_id, rx.wrong_length, rx.unknown_motor, static_cast<unsigned long long>(st.tx_full),
               static_cast<unsigned long long>(ring->dropped()), allocs);
  std::fputs(stats, stdout);
  if (stage) {
    std::FILE* js = std::fopen(stage->File("fw_stats.json").c_str(), "w");
    log_ok = log_ok && js != nullptr && std::fputs(stats, js) >= 0;
    if (js != nullptr) log_ok = std::fclose(js) == 0 && log_ok;
    if (!log_ok) throw std::runtime_error(o.log_dir + ": writing the log failed");
    stage->Commit();
    std::fprintf(stderr, "agat-fw: wrote %s/fw_log.csv, %s/fw_stats.json\n", o.log_dir.c_str(), o.log_dir.c_str());
  }
  if (allocs != 0) return 4;
  if (node->state() == fw::NodeState::kFault) return 3;
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"agat-fw: the AGAT firmware on Linux, driving MIT/AK drives over SocketCAN"};
  Options o;
  app.add_option("--can", o.can, "CAN interface (vcan0, can0, ...)")->required();
  app.add_option("--config", o.config, "scenario file (YAML): gains, reference, limits, rate, duration")
      ->required();
  app.add_flag("--lockstep", o.lockstep,
               "no real-time pacing: after each command wait for every drive's reply (with agat-plant --lockstep)");
  app.add_option("--log", o.log_dir, "write fw_log.csv (one row per cycle) and fw_stats.json into this folder");
  app.add_option("--duration-s", o.duration_s, "run this long after arming instead of the scenario's duration_s")
      ->check(CLI::PositiveNumber);
  app.add_option("--priority", o.priority, "SCHED_FIFO priority of the loop")->check(CLI::Range(1, 99));
  app.add_option("--lockstep-wait-ms", o.lockstep_wait_ms, "lockstep: how long to wait for the replies")
      ->check(CLI::Range(1, 60000));
  CLI11_PARSE(app, argc, argv);
  struct sigaction sa {};
  sa.sa_handler = OnSignal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  try {
    const sim::Scenario s = sim::LoadScenario(o.config);
    switch (s.links_count() * 10 + s.passive_count()) {
      case 21: return RunTyped<2, 1>(o, s);
      case 31: return RunTyped<3, 1>(o, s);
      case 41: return RunTyped<4, 1>(o, s);
      case 42: return RunTyped<4, 2>(o, s);
      default: break;
    }
    throw std::runtime_error(o.config + ": " + std::to_string(s.links_count()) + " links with " +
                             std::to_string(s.passive_count()) + " passive joints is not built in");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "agat-fw: %s\n", e.what());
    return 1;
  }
}
