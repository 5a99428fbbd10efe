#include "socketcan_port.hpp"

#include <errno.h>
#include <fcntl.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>

namespace hal {
namespace {

bool Fail(char* error, std::size_t size, const char* interface, const char* what, int err) {
  if (error != nullptr && size > 0) {
    if (err != 0) {
      std::snprintf(error, size, "CAN interface '%s': %s (%s)", interface, what, std::strerror(err));
    } else {
      std::snprintf(error, size, "CAN interface '%s': %s", interface, what);
    }
  }
  return false;
}

}  // namespace

SocketCanPort::~SocketCanPort() { Close(); }

void SocketCanPort::Close() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

bool SocketCanPort::Open(const char* interface, const std::uint32_t* ids, int count, char* error,
                         std::size_t error_size) {
  Close();
  if (interface == nullptr || interface[0] == '\0' || std::strlen(interface) >= IFNAMSIZ) {
    return Fail(error, error_size, interface == nullptr ? "" : interface, "not a valid interface name", 0);
  }
  if (count < 0 || count > kMaxIds) return Fail(error, error_size, interface, "too many receive IDs", 0);
  for (int i = 0; i < count; ++i) {
    if (ids[i] > CAN_SFF_MASK) return Fail(error, error_size, interface, "a receive ID is not an 11-bit ID", 0);
  }
  const int fd = ::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
  if (fd < 0) {
    return Fail(error, error_size, interface,
                "this kernel has no SocketCAN: socket(PF_CAN, SOCK_RAW, CAN_RAW) failed (load can and can-raw, "
                "or run the vcan tests in the VM)",
                errno);
  }
  const unsigned index = ::if_nametoindex(interface);
  if (index == 0) {
    const int err = errno;
    ::close(fd);
    char what[160];
    std::snprintf(what, sizeof what,
                  "no such interface (for a virtual bus: ip link add dev %s type vcan && ip link set up %s)",
                  interface, interface);
    return Fail(error, error_size, interface, what, err);
  }
  ifreq ifr{};
  std::strncpy(ifr.ifr_name, interface, IFNAMSIZ - 1);
  if (::ioctl(fd, SIOCGIFFLAGS, &ifr) == 0 && (ifr.ifr_flags & IFF_UP) == 0) {
    ::close(fd);
    char what[120];
    std::snprintf(what, sizeof what, "the interface is down (ip link set up %s)", interface);
    return Fail(error, error_size, interface, what, 0);
  }

  can_filter filters[kMaxIds];
  for (int i = 0; i < count; ++i) {
    filters[i].can_id = ids[i];
    filters[i].can_mask = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG;  // exactly this standard data frame ID
  }
  const can_err_mask_t err_mask = CAN_ERR_BUSOFF | CAN_ERR_CRTL | CAN_ERR_TX_TIMEOUT;
  const int one = 1;
  if (::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FILTER, count > 0 ? filters : nullptr,
                   static_cast<socklen_t>(sizeof(can_filter) * static_cast<std::size_t>(count))) != 0 ||
      ::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &err_mask, sizeof err_mask) != 0 ||
      ::setsockopt(fd, SOL_SOCKET, SO_TIMESTAMP, &one, sizeof one) != 0) {
    const int err = errno;
    ::close(fd);
    return Fail(error, error_size, interface, "setsockopt failed", err);
  }
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = static_cast<int>(index);
  if (::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    const int err = errno;
    ::close(fd);
    return Fail(error, error_size, interface, "bind failed (is it a CAN interface?)", err);
  }
  fd_ = fd;
  counters_ = SocketCanCounters{};
  return true;
}

CanStatus SocketCanPort::Send(const fw::CanFrame& frame) {
  if (fd_ < 0 || frame.len > 8 || frame.id > CAN_SFF_MASK) return CanStatus::kBusError;
  can_frame f{};
  f.can_id = frame.id;
  f.can_dlc = frame.len;
  std::memcpy(f.data, frame.data.data(), frame.len);
  const ssize_t n = ::write(fd_, &f, sizeof f);
  if (n == static_cast<ssize_t>(sizeof f)) {
    ++counters_.tx_frames;
    return CanStatus::kOk;
  }
  if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == ENOBUFS)) {
    ++counters_.tx_full;
    return CanStatus::kTxFull;
  }
  ++counters_.tx_errors;
  return (n < 0 && errno == ENETDOWN) ? CanStatus::kBusOff : CanStatus::kBusError;
}

CanStatus SocketCanPort::Receive(fw::CanFrame* frame) {
  if (fd_ < 0) return CanStatus::kBusError;
  can_frame f{};
  iovec iov{&f, sizeof f};
  alignas(cmsghdr) char control[CMSG_SPACE(sizeof(timeval))];
  msghdr msg{};
  msg.msg_iov = &iov;
  msg.msg_iovlen = 1;
  msg.msg_control = control;
  msg.msg_controllen = sizeof control;
  const ssize_t n = ::recvmsg(fd_, &msg, MSG_DONTWAIT);
  if (n < 0) {
    if (errno == EAGAIN || errno == EWOULDBLOCK) return CanStatus::kWouldBlock;
    ++counters_.rx_errors;
    return errno == ENETDOWN ? CanStatus::kBusOff : CanStatus::kBusError;
  }
  if (n != static_cast<ssize_t>(sizeof f)) {
    ++counters_.bad_frames;
    return CanStatus::kWouldBlock;  // nothing usable received
  }
  if ((f.can_id & CAN_ERR_FLAG) != 0) {
    ++counters_.error_frames;
    if ((f.can_id & CAN_ERR_BUSOFF) != 0) {
      ++counters_.bus_off;
      return CanStatus::kBusOff;
    }
    if ((f.can_id & CAN_ERR_CRTL) != 0) ++counters_.controller;
    if ((f.can_id & CAN_ERR_TX_TIMEOUT) != 0) ++counters_.tx_timeout;
    return CanStatus::kBusError;
  }
  if ((f.can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG)) != 0 || f.can_dlc > 8) {
    ++counters_.bad_frames;
    return CanStatus::kWouldBlock;
  }
  frame->id = f.can_id & CAN_SFF_MASK;
  frame->len = f.can_dlc;
  frame->data.fill(0);
  std::memcpy(frame->data.data(), f.data, f.can_dlc);
  frame->rx_timestamp_us = 0;
  for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c != nullptr; c = CMSG_NXTHDR(&msg, c)) {
    if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SCM_TIMESTAMP) {
      timeval tv{};
      std::memcpy(&tv, CMSG_DATA(c), sizeof tv);
      frame->rx_timestamp_us =
          static_cast<std::uint64_t>(tv.tv_sec) * 1000000ULL + static_cast<std::uint64_t>(tv.tv_usec);
    }
  }
  ++counters_.rx_frames;
  return CanStatus::kOk;
}

bool SocketCanPort::WaitReadable(int timeout_us) const {
  if (fd_ < 0) return false;
  pollfd p{fd_, POLLIN, 0};
  timespec ts{timeout_us / 1000000, static_cast<long>(timeout_us % 1000000) * 1000L};
  return ::ppoll(&p, 1, &ts, nullptr) > 0 && (p.revents & POLLIN) != 0;
}

}  // namespace hal
