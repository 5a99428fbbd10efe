// The SocketCAN backend (Linux): a non-blocking raw CAN socket bound to one
// interface (vcan0, can0, ...). Classic frames with 11-bit IDs only.
//
//   - CAN_RAW_FILTER: only the IDs given to Open() reach the port (the
//     kernel drops the rest: a foreign-ID flood costs the loop nothing).
//   - CAN_RAW_ERR_FILTER: bus-off, controller problems (error warning /
//     passive, overflows) and tx timeout are received as error frames and
//     reported by Receive() as kBusOff / kBusError, and counted.
//   - Receive timestamps: the kernel's receive time (SO_TIMESTAMP,
//     CLOCK_REALTIME, microseconds).
//   - Send: EAGAIN / ENOBUFS (the interface queue is full) return kTxFull
//     and are counted, never retried here; the caller decides.
// Open() fails with a message naming the interface when the kernel has no
// SocketCAN, the interface does not exist, is not CAN, or is down.
//
// Not real-time safe: Open() and Close(). Real-time safe: Send(), Receive()
// (one syscall each, no allocation).
#pragma once

#include <cstddef>
#include <cstdint>

#include "hal/can_port.hpp"

namespace hal {

struct SocketCanCounters {
  std::uint64_t rx_frames = 0;
  std::uint64_t tx_frames = 0;
  std::uint64_t tx_full = 0;       // EAGAIN / ENOBUFS on send
  std::uint64_t tx_errors = 0;     // other send errors (ENETDOWN, ...)
  std::uint64_t rx_errors = 0;     // receive errors other than EAGAIN
  std::uint64_t error_frames = 0;  // error frames received
  std::uint64_t bus_off = 0;
  std::uint64_t controller = 0;    // CAN_ERR_CRTL (error warning / passive, overflow)
  std::uint64_t tx_timeout = 0;    // CAN_ERR_TX_TIMEOUT
  std::uint64_t bad_frames = 0;    // extended / RTR / short reads: dropped
};

class SocketCanPort final : public CanPort {
 public:
  static constexpr int kMaxIds = 16;

  SocketCanPort() = default;
  ~SocketCanPort() override;
  SocketCanPort(const SocketCanPort&) = delete;
  SocketCanPort& operator=(const SocketCanPort&) = delete;

  // Opens `interface` receiving only the standard IDs ids[0..count). On
  // failure returns false and writes a message naming the interface.
  bool Open(const char* interface, const std::uint32_t* ids, int count, char* error, std::size_t error_size);
  void Close();
  bool is_open() const { return fd_ >= 0; }

  CanStatus Send(const fw::CanFrame& frame) override;
  CanStatus Receive(fw::CanFrame* frame) override;

  // Waits up to timeout_us for something to receive (for lockstep and tools,
  // not for the real-time path). Returns true when readable.
  bool WaitReadable(int timeout_us) const;

  int fd() const { return fd_; }
  const SocketCanCounters& counters() const { return counters_; }

 private:
  int fd_ = -1;
  SocketCanCounters counters_{};
};

}  // namespace hal
