// The firmware node: the drives, arming and disarming around the control
// step. Platform-free: the application (Linux, MCU, the in-process SIL)
// feeds it received frames, calls Cycle() once per period and sends the
// frames it returns. The node never blocks and never allocates.
//
// States (issue #4; the safety supervisor of issue #5 refines them):
//   disabled --Start()--> arming --all drives replied, sane--> running
//   arming --timeout / a reply at an encoding limit--> disarming (fault)
//   running --duration reached / RequestStop()--> disarming
//   running --a drive silent for feedback_timeout periods--> disarming (fault)
//   disarming: one cycle of zero torque to every drive, then one cycle of
//              exit-motor-mode frames, then done (or fault, latched).
//
// Arming: enter motor mode on every drive (an AK drive answers with its
// state), wait up to arm_timeout periods for a fresh reply from each, check
// none is at an encoding limit, then run. The first running cycle is the
// one in which the last reply arrived.
//
// Running cycle k (t = k / rate_hz): the latest replies -> the control step
// -> one torque command per drive (an actuated joint's torque, zero for a
// passive joint's drive).
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>

#include "fw/can_frame.hpp"
#include "fw/control_step.hpp"
#include "fw/error_code.hpp"
#include "fw/mit_drive_set.hpp"

namespace fw {

enum class NodeState : std::uint8_t {
  kDisabled = 0,
  kArming = 1,
  kRunning = 2,
  kDisarming = 3,
  kDone = 4,
  kFault = 5,
};

constexpr const char* NodeStateName(NodeState s) {
  switch (s) {
    case NodeState::kDisabled: return "disabled";
    case NodeState::kArming: return "arming";
    case NodeState::kRunning: return "running";
    case NodeState::kDisarming: return "disarming";
    case NodeState::kDone: return "done";
    case NodeState::kFault: return "fault";
  }
  return "unknown";
}

template <typename Scalar>
struct NodeTiming {
  Scalar rate_hz = Scalar(1000);
  std::uint32_t arm_timeout_periods = 500;      // 0.5 s at 1 kHz
  std::uint32_t feedback_timeout_periods = 20;  // 20 ms at 1 kHz
  std::int64_t run_steps = -1;                  // run k = 0..run_steps, then disarm; -1 = until stopped
};

// What one cycle did (for the log; copied out by value).
template <typename Scalar, int N, int L>
struct CycleRecord {
  std::uint64_t cycle = 0;   // cycles since Start()
  std::int64_t k = -1;       // running step index, -1 outside running
  Scalar t_s{};              // k / rate_hz
  NodeState state = NodeState::kDisabled;
  ErrorCode code = ErrorCode::kOk;            // the node's latched fault
  ControlOutput<Scalar, N, L> control{};      // valid when k >= 0
  Eigen::Matrix<Scalar, N, 1> q_rad = Eigen::Matrix<Scalar, N, 1>::Zero();      // as measured
  Eigen::Matrix<Scalar, N, 1> dq_rad_s = Eigen::Matrix<Scalar, N, 1>::Zero();
  Eigen::Matrix<Scalar, N, 1> command_Nm = Eigen::Matrix<Scalar, N, 1>::Zero(); // t_ff sent, per drive
  bool sent_torque = false;  // this cycle sent torque commands
  bool drive_limited = false;  // the step's torque was clamped to the drive's range
  bool all_fresh = false;    // every drive had replied since the previous cycle
};

template <typename Scalar, int N, int L, typename Drives = MitDriveSet<Scalar, N>>
class FirmwareNode {
 public:
  static constexpr int kM = N - L;
  static constexpr int kMaxFrames = N;  // frames sent per cycle
  using VecN = Eigen::Matrix<Scalar, N, 1>;
  using Record = CycleRecord<Scalar, N, L>;
  using Frames = std::array<CanFrame, N>;

  // `control` must already be initialised (ControlStep::Init).
  ErrorCode Init(const ControlStep<Scalar, N, L>& control, const typename Drives::Config& drives,
                 const NodeTiming<Scalar>& timing) {
    if (!(timing.rate_hz > Scalar(0)) || !std::isfinite(timing.rate_hz) || timing.arm_timeout_periods == 0 ||
        timing.feedback_timeout_periods == 0) {
      return ErrorCode::kNodeConfigInvalid;
    }
    const ErrorCode code = drives_.Init(drives);
    if (code != ErrorCode::kOk) return code;
    control_ = control;
    timing_ = timing;
    state_ = NodeState::kDisabled;
    code_ = ErrorCode::kOk;
    return ErrorCode::kOk;
  }

  NodeState state() const { return state_; }
  ErrorCode code() const { return code_; }
  const Drives& drives() const { return drives_; }
  const Record& record() const { return rec_; }
  bool Finished() const { return state_ == NodeState::kDone || state_ == NodeState::kFault; }

  void Start() {
    if (state_ != NodeState::kDisabled) return;
    state_ = NodeState::kArming;
    cycle_ = 0;
    phase_cycles_ = 0;
    k_ = 0;
    stop_requested_ = false;
  }
  // Takes effect at the next cycle (call it from the loop, e.g. when a
  // signal handler has set a flag).
  void RequestStop() { stop_requested_ = true; }

  RxKind Receive(const CanFrame& f) { return drives_.Receive(f); }

  // One period. Fills *out with frames to send and returns how many.
  // CALLED IN THE REAL-TIME CONTEXT: no allocation, no I/O, bounded.
  int Cycle(Frames* out) {
    rec_.cycle = cycle_++;
    rec_.k = -1;
    rec_.sent_torque = false;
    rec_.drive_limited = false;
    rec_.all_fresh = drives_.AllFresh();
    int count = 0;
    switch (state_) {
      case NodeState::kDisabled:
      case NodeState::kDone:
      case NodeState::kFault:
        break;
      case NodeState::kArming:
        count = ArmingCycle(out);
        break;
      case NodeState::kRunning:
        count = RunningCycle(out);
        break;
      case NodeState::kDisarming:
        count = DisarmingCycle(out);
        break;
    }
    rec_.state = state_;
    rec_.code = code_;
    return count;
  }

 private:
  int ArmingCycle(Frames* out) {
    if (stop_requested_) return BeginDisarm(ErrorCode::kOk, out);
    if (phase_cycles_ == 0) {
      drives_.ClearFresh();
      drives_.EncodeSpecial(mit::Special::kEnterMotorMode, out);
      ++phase_cycles_;
      return N;
    }
    if (drives_.AllFresh()) {
      if (drives_.AnyAtLimit()) return BeginDisarm(ErrorCode::kArmFeedbackInvalid, out);
      state_ = NodeState::kRunning;
      missed_.fill(0);
      k_ = 0;
      return RunningCycle(out);
    }
    if (phase_cycles_++ >= timing_.arm_timeout_periods) return BeginDisarm(ErrorCode::kArmTimeout, out);
    return 0;
  }

  int RunningCycle(Frames* out) {
    if (stop_requested_) return BeginDisarm(ErrorCode::kOk, out);
    for (int i = 0; i < N; ++i) {
      auto& m = missed_[static_cast<std::size_t>(i)];
      m = drives_.feedback(i).fresh ? 0U : m + 1U;
      if (m >= timing_.feedback_timeout_periods) return BeginDisarm(ErrorCode::kFeedbackTimeout, out);
    }
    drives_.State(&rec_.q_rad, &rec_.dq_rad_s);
    drives_.ClearFresh();
    const Scalar t_s = static_cast<Scalar>(k_) / timing_.rate_hz;
    const auto& o = control_.Step(t_s, rec_.q_rad, rec_.dq_rad_s, Scalar(1) / timing_.rate_hz);
    rec_.control = o;
    rec_.k = k_;
    rec_.t_s = t_s;
    rec_.command_Nm.setZero();
    const auto& part = control_.partition();
    // The drive's own range bounds what a frame can carry: clamp here so
    // that the log shows what the drive is told (before quantisation).
    const auto& range = drives_.config().profile.torque_Nm;
    rec_.drive_limited = false;
    for (int i = 0; i < kM; ++i) {
      const Scalar u = o.torque_Nm(i);
      const Scalar c = u > range.max ? range.max : (u < range.min ? range.min : u);
      rec_.drive_limited = rec_.drive_limited || c != u;
      rec_.command_Nm(part.Act(i)) = c;
    }
    drives_.EncodeTorques(rec_.command_Nm, out);
    rec_.sent_torque = true;
    if (timing_.run_steps >= 0 && k_ >= timing_.run_steps) {
      state_ = NodeState::kDisarming;  // after this, the last step
      phase_cycles_ = 0;
    }
    ++k_;
    return N;
  }

  int BeginDisarm(ErrorCode why, Frames* out) {
    if (code_ == ErrorCode::kOk) code_ = why;
    state_ = NodeState::kDisarming;
    phase_cycles_ = 0;
    return DisarmingCycle(out);
  }

  int DisarmingCycle(Frames* out) {
    if (phase_cycles_ == 0) {
      ++phase_cycles_;
      rec_.command_Nm.setZero();
      drives_.EncodeTorques(rec_.command_Nm, out);
      rec_.sent_torque = true;
      return N;
    }
    drives_.EncodeSpecial(mit::Special::kExitMotorMode, out);
    state_ = code_ == ErrorCode::kOk ? NodeState::kDone : NodeState::kFault;
    return N;
  }

  Drives drives_{};
  ControlStep<Scalar, N, L> control_{};
  NodeTiming<Scalar> timing_{};
  Record rec_{};
  std::array<std::uint32_t, N> missed_{};
  NodeState state_ = NodeState::kDisabled;
  ErrorCode code_ = ErrorCode::kOk;
  std::uint64_t cycle_ = 0;
  std::uint32_t phase_cycles_ = 0;
  std::int64_t k_ = 0;
  bool stop_requested_ = false;
};

}  // namespace fw
