// The SocketCAN port against the real kernel's vcan (run where vcan0 exists:
// natively or in the VM; label vcan). vcan0 must be up; vcan1 is created
// down by the harness to test the "interface down" message.
#include <catch2/catch.hpp>

#include <linux/can.h>
#include <linux/can/error.h>
#include <net/if.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstring>
#include <string>

#include "socketcan_port.hpp"

using hal::CanStatus;

namespace {
fw::CanFrame Frame(std::uint32_t id, std::uint8_t len, std::uint8_t first) {
  fw::CanFrame f;
  f.id = id;
  f.len = len;
  for (std::uint8_t i = 0; i < len; ++i) f.data[i] = static_cast<std::uint8_t>(first + i);
  return f;
}
// Waits a little for a frame (vcan delivers at once, the VM may be slow).
CanStatus ReceiveSoon(hal::SocketCanPort& p, fw::CanFrame* f) {
  p.WaitReadable(200000);
  return p.Receive(f);
}
}  // namespace

TEST_CASE("open names the interface when it is missing or down", "[vcan][socketcan]") {
  hal::SocketCanPort p;
  char error[256];
  const std::uint32_t id = 0;
  CHECK_FALSE(p.Open("nosuchcan7", &id, 1, error, sizeof error));
  CHECK_THAT(std::string(error), Catch::Contains("'nosuchcan7'") && Catch::Contains("no such interface"));
  CHECK_FALSE(p.Open("vcan1", &id, 1, error, sizeof error));
  CHECK_THAT(std::string(error), Catch::Contains("'vcan1'") && Catch::Contains("down"));
  CHECK_FALSE(p.Open("lo", &id, 1, error, sizeof error));
  CHECK_THAT(std::string(error), Catch::Contains("'lo'"));
  CHECK_FALSE(p.is_open());
}

TEST_CASE("frames cross vcan0 with timestamps; the filter keeps only our IDs", "[vcan][socketcan]") {
  hal::SocketCanPort a, b;
  char error[256];
  const std::uint32_t a_ids[] = {0};
  const std::uint32_t b_ids[] = {1, 2};
  REQUIRE(a.Open("vcan0", a_ids, 1, error, sizeof error));
  REQUIRE(b.Open("vcan0", b_ids, 2, error, sizeof error));
  fw::CanFrame f;
  CHECK(b.Receive(&f) == CanStatus::kWouldBlock);  // non-blocking, nothing yet
  REQUIRE(a.Send(Frame(0x123, 8, 0x10)) == CanStatus::kOk);  // foreign: filtered by the kernel
  REQUIRE(a.Send(Frame(1, 8, 0x20)) == CanStatus::kOk);
  REQUIRE(a.Send(Frame(2, 3, 0x30)) == CanStatus::kOk);
  REQUIRE(ReceiveSoon(b, &f) == CanStatus::kOk);
  CHECK(f.id == 1);
  CHECK(f.len == 8);
  CHECK(f.data[0] == 0x20);
  CHECK(f.data[7] == 0x27);
  const std::uint64_t t1 = f.rx_timestamp_us;
  CHECK(t1 > 0);
  REQUIRE(ReceiveSoon(b, &f) == CanStatus::kOk);
  CHECK(f.id == 2);
  CHECK(f.len == 3);
  CHECK(f.rx_timestamp_us >= t1);
  CHECK(ReceiveSoon(b, &f) == CanStatus::kWouldBlock);  // the 0x123 frame never arrived
  CHECK(a.Receive(&f) == CanStatus::kWouldBlock);       // no own frames
  CHECK(b.counters().rx_frames == 2);
  CHECK(a.counters().tx_frames == 3);
  // Frames the port cannot carry are refused without a syscall.
  CHECK(a.Send(Frame(0x800, 1, 0)) == CanStatus::kBusError);
}

TEST_CASE("error frames are reported as bus-off / bus error and counted", "[vcan][socketcan]") {
  hal::SocketCanPort p;
  char error[256];
  const std::uint32_t id = 0;
  REQUIRE(p.Open("vcan0", &id, 1, error, sizeof error));
  // A raw socket of the test's own injects error frames, as a controller
  // driver would deliver them (vcan passes them through).
  const int s = ::socket(PF_CAN, SOCK_RAW, CAN_RAW);
  REQUIRE(s >= 0);
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = static_cast<int>(if_nametoindex("vcan0"));
  REQUIRE(::bind(s, reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0);
  can_frame e{};
  e.can_id = CAN_ERR_FLAG | CAN_ERR_BUSOFF;
  e.can_dlc = CAN_ERR_DLC;
  REQUIRE(::write(s, &e, sizeof e) == static_cast<ssize_t>(sizeof e));
  e.can_id = CAN_ERR_FLAG | CAN_ERR_CRTL;
  e.data[1] = CAN_ERR_CRTL_RX_PASSIVE;
  REQUIRE(::write(s, &e, sizeof e) == static_cast<ssize_t>(sizeof e));
  e.can_id = CAN_ERR_FLAG | CAN_ERR_TX_TIMEOUT;
  REQUIRE(::write(s, &e, sizeof e) == static_cast<ssize_t>(sizeof e));
  ::close(s);
  fw::CanFrame f;
  CHECK(ReceiveSoon(p, &f) == CanStatus::kBusOff);
  CHECK(ReceiveSoon(p, &f) == CanStatus::kBusError);
  CHECK(ReceiveSoon(p, &f) == CanStatus::kBusError);
  CHECK(p.counters().error_frames == 3);
  CHECK(p.counters().bus_off == 1);
  CHECK(p.counters().controller == 1);
  CHECK(p.counters().tx_timeout == 1);
}
