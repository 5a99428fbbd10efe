// The product image's cycle, without registers: the firmware node in float
// (built from the generated configuration, board_config::kNodeConfig), the
// operator link (status frames out, E2E-protected start/stop/clear in,
// fw/board_protocol.hpp), and one CAN port (hal::CanPort: bxCAN on the board,
// the PIL's serial-line port, or a host bus in the tests). main.cpp wires it
// to the hardware; the PIL variant differs only in the port.
//
// One call of Cycle() per tick:
//   1. drain the port (bounded): a frame on board.command_id goes to the
//      link (start only when disabled; stop = safe stop; clear = Clear() and
//      the port's bus-off recovery), any other frame to the node; receive
//      statuses become the node's BusReport (bus-off, bus errors);
//   2. the node's cycle with that report (overrun: the tick's);
//   3. the node's frames, then the status frames when due;
//   4. what the sends said (tx_full, bus-off) goes into the next report.
// The board never starts by itself: a run begins with a start command.
// CALLED IN THE REAL-TIME CONTEXT: bounded, no allocation.
#pragma once

#include <cstdint>

#include "fw/board_protocol.hpp"
#include "fw/error_code.hpp"
#include "fw/firmware_node.hpp"
#include "fw/node_config.hpp"
#include "hal/can_port.hpp"

namespace board {

struct AppCounters {
  std::uint32_t cycles = 0;
  std::uint32_t overruns = 0;       // ticks that came while a cycle ran (the tick's count)
  std::uint32_t rx_frames = 0;
  std::uint32_t rx_bus_errors = 0;
  std::uint32_t bus_off = 0;        // receive or send statuses that said bus-off
  std::uint32_t tx_full = 0;
  std::uint32_t status_tx_failed = 0;
  std::uint32_t starts = 0;
  std::uint32_t starts_refused = 0;  // a start while the board is not on its planned clock
  std::uint32_t stops = 0;
  std::uint32_t clears = 0;
};

// The at-most frames drained per cycle: 2 per joint (the reply and a
// duplicate), a command, margin; the rest wait for the next cycle.
inline constexpr int kMaxRxPerCycle = 32;

template <int N, int L>
class BoardApp {
 public:
  using Node = fw::FirmwareNode<float, N, L>;
  using Link = fw::board::OperatorLink<float, N>;

  // `recover` is called on a clear command (the bxCAN driver's bus-off
  // recovery); may be null.
  using RecoverFn = void (*)(void* context);

  fw::ErrorCode Init(const fw::NodeConfig<float>& config, hal::CanPort* port, RecoverFn recover = nullptr,
                     void* recover_context = nullptr) {
    port_ = port;
    recover_ = recover;
    recover_context_ = recover_context;
    command_id_ = config.board.command_id;
    const fw::ErrorCode code = node_.Init(config, -1);
    if (code != fw::ErrorCode::kOk) return code;
    return link_.Init(config.board, config.rate_hz);
  }

  // At boot, after a watchdog reset (hal/stm32f4/iwdg.hpp BootSafe).
  void LatchWatchdogReset() { node_.LatchWatchdogReset(); }
  // At boot, when the clock is not the planned one (`board_code`: the
  // hal/stm32f4 code): the node latches board_clock (223) as soon as it is
  // idle (after a watchdog reset's safe stop), start commands are refused,
  // and the node can never be cleared.
  void RefuseArming(std::uint32_t board_code) {
    clock_ok_ = false;
    clock_code_ = board_code;
  }

  // One tick. `overrun`: the tick came while the previous cycle ran.
  void Cycle(bool overrun) {
    ++counters_.cycles;
    if (overrun) ++counters_.overruns;
    fw::BusReport report = pending_;
    pending_ = fw::BusReport{};
    report.overrun = overrun;
    for (int i = 0; i < kMaxRxPerCycle; ++i) {
      fw::CanFrame f;
      const hal::CanStatus r = port_->Receive(&f);
      if (r == hal::CanStatus::kWouldBlock) break;
      if (r == hal::CanStatus::kOk) {
        ++counters_.rx_frames;
        OnFrame(f);
      } else if (r == hal::CanStatus::kBusOff) {
        ++counters_.bus_off;
        report.bus_off = true;
      } else {
        ++counters_.rx_bus_errors;
        ++report.bus_errors;
      }
    }
    if (!clock_ok_ && node_.fault().code != fw::FaultCode::kBoardClock) {
      node_.LatchBoardClock(static_cast<float>(clock_code_));  // takes effect once idle
    }
    node_.Report(report);
    const int n = node_.Cycle(&out_);
    for (int i = 0; i < n; ++i) Note(port_->Send(out_[static_cast<std::size_t>(i)]), false);
    if (link_.Due()) fw::board::Observe(node_, counters_.overruns, &observed_);  // only read then
    const int ns = link_.Cycle(observed_, &status_);
    for (int i = 0; i < ns; ++i) Note(port_->Send(status_[static_cast<std::size_t>(i)]), true);
  }

  const Node& node() const { return node_; }
  const Link& link() const { return link_; }
  const AppCounters& counters() const { return counters_; }

 private:
  void OnFrame(const fw::CanFrame& f) {
    if (f.id != command_id_) {
      node_.Receive(f);
      return;
    }
    const fw::board::CommandResult r = link_.Receive(f, node_.state());
    switch (r.action) {
      case fw::board::Command::kStart:
        if (!clock_ok_) {
          ++counters_.starts_refused;
          break;
        }
        node_.Start();
        ++counters_.starts;
        break;
      case fw::board::Command::kStop:
        node_.RequestStop();
        ++counters_.stops;
        break;
      case fw::board::Command::kClear:
        if (node_.Clear() && recover_ != nullptr) recover_(recover_context_);
        ++counters_.clears;
        break;
      case fw::board::Command::kNone:
        break;
    }
  }

  // A send's status, for the next cycle's report.
  void Note(hal::CanStatus s, bool status_frame) {
    switch (s) {
      case hal::CanStatus::kOk:
      case hal::CanStatus::kWouldBlock:
        return;
      case hal::CanStatus::kBusOff:
        ++counters_.bus_off;
        pending_.bus_off = true;
        return;
      case hal::CanStatus::kTxFull:
        if (status_frame) {
          ++counters_.status_tx_failed;  // a late status frame is not the node's problem
        } else {
          ++counters_.tx_full;
          ++pending_.tx_full;
        }
        return;
      case hal::CanStatus::kBusError:
        ++pending_.bus_errors;
        return;
    }
  }

  Node node_{};
  Link link_{};
  typename Node::Frames out_{};
  typename Link::Frames status_{};
  fw::board::NodeObservation<float, N> observed_{};
  fw::BusReport pending_{};
  AppCounters counters_{};
  hal::CanPort* port_ = nullptr;
  RecoverFn recover_ = nullptr;
  void* recover_context_ = nullptr;
  std::uint32_t command_id_ = 0;
  std::uint32_t clock_code_ = 0;
  bool clock_ok_ = true;
};

}  // namespace board
