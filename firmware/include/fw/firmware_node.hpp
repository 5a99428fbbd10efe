// The firmware node: the drives, the safety supervisor and the control step.
// Platform-free: the application (Linux, MCU, the in-process SIL) feeds it
// received frames and this period's bus and timing observations, calls
// Cycle() once per period and sends the frames it returns. The node never
// blocks and never allocates.
//
// States (fw/supervisor.hpp, docs/safety.md):
//   disabled --Start()--> arming --every drive replied, sane--> running
//   arming --timeout / a reply at an encoding limit / infeasible reference--> fault path
//   running --duration reached / RequestStop()--> safe stop --> disabled
//   running --a fault--> safe stop (braking, if the feedback is trustworthy) --> fault (latched)
//   fault --Clear()--> disabled (never straight back to running)
//   disabled --LatchWatchdogReset() at boot--> safe stop (zero torque, exit
//     motor mode) --> fault (latched)
// Safe stop: bounded damping torque -kd * dq on the actuated joints (zero on
// the passive ones) until every actuated |dq| is small or a timeout; then
// one cycle of zero torque to every drive; then one cycle of exit motor mode.
// A fault whose reaction is "zero torque" (the feedback cannot be trusted)
// skips the braking.
//
// Arming: enter motor mode on every drive (an AK drive answers with its
// state), wait up to arm_timeout periods for a fresh reply from each, check
// none is at an encoding limit, then run. The first running cycle is the one
// in which the last reply arrived.
//
// Running cycle k (t = k / rate_hz): bus and timing checks, per-drive
// feedback checks (timeout, staleness, saturation, implausible jumps), the
// state checks (non-finite, travel, velocity envelope), the control step,
// its checks (the law's refusals, coupling, torque saturation), then one
// torque command per drive (clamped; zero for a passive joint's drive).
// With the supervisor disabled (the bare law, for studies) only the checks
// the protocol needs remain: arming, feedback timeout, bus-off, non-finite.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cmath>
#include <cstdint>

#include "fw/can_frame.hpp"
#include "fw/control_step.hpp"
#include "fw/error_code.hpp"
#include "fw/mit_drive_set.hpp"
#include "fw/reference.hpp"
#include "fw/supervisor.hpp"

namespace fw {

using NodeState = SupervisorState;
constexpr const char* NodeStateName(NodeState s) { return SupervisorStateName(s); }

template <typename Scalar>
struct NodeTiming {
  Scalar rate_hz = Scalar(1000);
  std::int64_t run_steps = -1;  // run k = 0..run_steps, then stop; -1 = until stopped
};

// What the application saw this period, reported before Cycle().
struct BusReport {
  bool overrun = false;          // the loop woke more than one period late
  bool bus_off = false;          // the controller reported bus-off
  std::uint32_t bus_errors = 0;  // error frames / controller problems this period
  std::uint32_t tx_full = 0;     // frames that could not be queued last period
};

// What one cycle did (for the log; copied out by value).
template <typename Scalar, int N, int L>
struct CycleRecord {
  std::uint64_t cycle = 0;   // cycles since Start()
  std::int64_t k = -1;       // running step index, -1 outside running
  Scalar t_s{};              // k / rate_hz
  NodeState state = NodeState::kDisabled;
  FaultRecord<Scalar> fault{};                 // the latched fault, if any
  std::uint32_t limit_flags = 0;               // LimitBit(...) of this cycle
  ControlOutput<Scalar, N, L> control{};       // valid when k >= 0
  Eigen::Matrix<Scalar, N, 1> q_rad = Eigen::Matrix<Scalar, N, 1>::Zero();      // as used
  Eigen::Matrix<Scalar, N, 1> dq_rad_s = Eigen::Matrix<Scalar, N, 1>::Zero();
  Eigen::Matrix<Scalar, N, 1> command_Nm = Eigen::Matrix<Scalar, N, 1>::Zero(); // t_ff sent, per drive
  bool sent_torque = false;    // this cycle sent torque commands
  bool drive_limited = false;  // the step's torque was clamped (limit or the drive's range)
  bool all_fresh = false;      // every drive had replied since the previous cycle
};

template <typename Scalar, int N, int L, typename Drives = MitDriveSet<Scalar, N>>
class FirmwareNode {
 public:
  static constexpr int kM = N - L;
  using VecN = Eigen::Matrix<Scalar, N, 1>;
  using Record = CycleRecord<Scalar, N, L>;
  using Frames = std::array<CanFrame, N>;
  // Test hook (fault injection): may modify the measured state before the
  // checks. Null in production.
  using MeasureHook = void (*)(void* context, std::int64_t k, VecN* q_rad, VecN* dq_rad_s);

  // `control` must already be initialised (ControlStep::Init).
  ErrorCode Init(const ControlStep<Scalar, N, L>& control, const typename Drives::Config& drives,
                 const NodeTiming<Scalar>& timing, const SupervisorConfig<Scalar>& supervisor,
                 bool supervise = true) {
    if (!(timing.rate_hz > Scalar(0)) || !std::isfinite(timing.rate_hz) || !supervisor.Valid()) {
      return ErrorCode::kNodeConfigInvalid;
    }
    const ErrorCode code = drives_.Init(drives);
    if (code != ErrorCode::kOk) return code;
    control_ = control;
    timing_ = timing;
    cfg_ = supervisor;
    supervise_ = supervise;
    period_s_ = Scalar(1) / timing.rate_hz;
    // A sample may move at most margin * v_max per period since the last
    // accepted one, plus two codes of quantisation.
    jump_rate_rad_ = cfg_.jump_margin * drives.profile.velocity_rad_s.max * period_s_;
    jump_floor_rad_ = Scalar(2) * drives.profile.position_rad.Resolution();
    // The command bounds: the limit and what the drive's frame can carry;
    // braking also within its own bound.
    const auto& range = drives.profile.torque_Nm;
    torque_hi_Nm_ = cfg_.torque_limit_Nm < range.max ? cfg_.torque_limit_Nm : range.max;
    torque_lo_Nm_ = -cfg_.torque_limit_Nm > range.min ? -cfg_.torque_limit_Nm : range.min;
    brake_max_Nm_ = cfg_.safestop_max_torque_Nm < torque_hi_Nm_ ? cfg_.safestop_max_torque_Nm : torque_hi_Nm_;
    state_ = NodeState::kDisabled;
    fault_ = FaultRecord<Scalar>{};
    initialised_ = true;
    return ErrorCode::kOk;
  }

  NodeState state() const { return state_; }
  const FaultRecord<Scalar>& fault() const { return fault_; }
  const Drives& drives() const { return drives_; }
  const Record& record() const { return rec_; }
  const SupervisorConfig<Scalar>& supervisor_config() const { return cfg_; }
  // A run has ended: stopped normally (back to disabled) or latched a fault.
  bool Finished() const { return finished_; }
  void SetMeasureHook(MeasureHook hook, void* context) {
    hook_ = hook;
    hook_context_ = context;
  }

  // Disabled -> arming. Refused (fault) when not initialised or when the
  // reference is infeasible.
  void Start() {
    if (state_ != NodeState::kDisabled) return;
    cycle_ = 0;
    phase_ = 0;
    k_ = 0;
    stop_requested_ = false;
    finished_ = false;
    ran_ = false;
    state_ = NodeState::kArming;
    if (!initialised_) {
      Latch(FaultCode::kNotInitialised, -1, Scalar(0), Scalar(0));
      return;
    }
    for (const Reference<Scalar>& r : control_.references()) {
      const Scalar v = MaxSpeed(r);
      const Scalar a = MaxAcceleration(r);
      if (!(v <= cfg_.ref_max_speed_rad_s)) {
        Latch(FaultCode::kReferenceInfeasible, -1, v, cfg_.ref_max_speed_rad_s);
        return;
      }
      if (!(a <= cfg_.ref_max_accel_rad_s2)) {
        Latch(FaultCode::kReferenceInfeasible, -1, a, cfg_.ref_max_accel_rad_s2);
        return;
      }
    }
  }
  // Takes effect at the next cycle (call it from the loop, e.g. when a
  // signal handler has set a flag).
  void RequestStop() { stop_requested_ = true; }
  // Fault -> disabled. Returns false in any other state.
  bool Clear() {
    if (state_ != NodeState::kFault) return false;
    fault_ = FaultRecord<Scalar>{};
    state_ = NodeState::kDisabled;
    return true;
  }
  // At boot, after a watchdog reset (mcu::stm32f4::BootSafe): the safe state
  // first, then latched until cleared. The drives may still be in motor
  // mode, holding the last torque the hung firmware sent, so the next two
  // cycles send zero torque and then exit motor mode to every drive (the
  // tail of a safe stop, without braking: the state is unknown); then the
  // node is in fault, and Start() is refused until Clear().
  void LatchWatchdogReset() {
    if (state_ != NodeState::kDisabled) return;
    NoteFault(FaultCode::kWatchdogReset, -1, Scalar(0), Scalar(0));
    ran_ = false;
    finished_ = false;
    state_ = NodeState::kSafeStop;
    stop_phase_ = StopPhase::kZeroTorque;
  }

  RxKind Receive(const CanFrame& f) {
    const RxKind kind = drives_.Receive(f);
    if (kind != RxKind::kFeedback) pending_flags_ |= LimitBit(LimitCode::kIgnoredFrame);
    return kind;
  }
  void Report(const BusReport& r) { bus_ = r; }

  // One period. Fills *out with frames to send and returns how many.
  // CALLED IN THE REAL-TIME CONTEXT: no allocation, no I/O, bounded.
  int Cycle(Frames* out) {
    rec_.cycle = cycle_++;
    rec_.k = -1;
    rec_.sent_torque = false;
    rec_.drive_limited = false;
    rec_.limit_flags = pending_flags_;
    pending_flags_ = 0;
    rec_.all_fresh = drives_.AllFresh();
    int count = 0;
    switch (state_) {
      case NodeState::kDisabled:
      case NodeState::kFault:
        break;
      case NodeState::kArming:
        count = ArmingCycle(out);
        break;
      case NodeState::kRunning:
        count = RunningCycle(out);
        break;
      case NodeState::kSafeStop:
        count = SafeStopCycle(out);
        break;
    }
    bus_ = BusReport{};
    rec_.state = state_;
    rec_.fault = fault_;
    return count;
  }

 private:
  enum class StopPhase : std::uint8_t { kBrake = 0, kZeroTorque = 1, kExit = 2 };

  int ArmingCycle(Frames* out) {
    if (stop_requested_) return BeginStop(FaultCode::kNone, -1, Scalar(0), Scalar(0), out);
    if (bus_.bus_off) return BeginStop(FaultCode::kBusOff, -1, Scalar(1), Scalar(0), out);
    if (phase_ == 0) {
      drives_.ClearFresh();
      drives_.EncodeSpecial(mit::Special::kEnterMotorMode, out);
      ++phase_;
      return N;
    }
    if (drives_.AllFresh()) {
      for (int i = 0; i < N; ++i) {
        if (drives_.feedback(i).at_limit) return BeginStop(FaultCode::kArmStateInvalid, i, Scalar(1), Scalar(0), out);
      }
      state_ = NodeState::kRunning;
      ran_ = true;
      for (int i = 0; i < N; ++i) {
        DriveWatch& w = watch_[static_cast<std::size_t>(i)];
        w = DriveWatch{};
        w.last = drives_.feedback(i).reply;
        w.q_rad = drives_.feedback(i).position_rad;
        w.dq_rad_s = drives_.feedback(i).reply.v_rad_s;
      }
      torque_run_ = coupling_run_ = overrun_run_ = bus_error_run_ = tx_full_run_ = Persistence{};
      k_ = 0;
      return RunningCycle(out);
    }
    if (phase_++ >= cfg_.arm_timeout_periods) {
      int silent = -1;
      for (int i = 0; i < N && silent < 0; ++i) {
        if (!drives_.feedback(i).fresh) silent = i;
      }
      return BeginStop(FaultCode::kArmTimeout, silent, static_cast<Scalar>(phase_ - 1),
                       static_cast<Scalar>(cfg_.arm_timeout_periods), out);
    }
    return 0;
  }

  // The per-drive feedback checks. Returns kNone or the fault to raise
  // (with *joint, *value, *threshold).
  FaultCode CheckFeedback(int* joint, Scalar* value, Scalar* threshold) {
    for (int i = 0; i < N; ++i) {
      DriveWatch& w = watch_[static_cast<std::size_t>(i)];
      const DriveFeedback<Scalar>& fb = drives_.feedback(i);
      *joint = i;
      if (w.age < 0xFFFFU) ++w.age;  // periods since the sample in use
      if (!fb.fresh) {
        if (++w.missed >= cfg_.feedback_timeout_periods) {
          *value = static_cast<Scalar>(w.missed);
          *threshold = static_cast<Scalar>(cfg_.feedback_timeout_periods);
          return FaultCode::kFeedbackTimeout;
        }
        continue;
      }
      w.missed = 0;
      if (supervise_ && fb.reply.v_at_limit) {  // the true speed may be beyond the range
        *value = fb.reply.v_rad_s;
        *threshold = drives_.config().profile.velocity_rad_s.max;
        return FaultCode::kEncoderSaturated;
      }
      if (supervise_) {
        const bool same = fb.reply.p_raw == w.last.p_raw && fb.reply.v_raw == w.last.v_raw &&
                          fb.reply.t_raw == w.last.t_raw;
        const bool torque = std::fabs(w.command_Nm) > cfg_.stale_min_torque_Nm;
        if (w.stale.Update(same && torque, cfg_.stale_periods)) {
          *value = static_cast<Scalar>(w.stale.run);
          *threshold = static_cast<Scalar>(cfg_.stale_periods);
          return FaultCode::kStaleFeedback;
        }
        // A position code at an end of the range is where the drive's
        // position wraps: suspect, rejected like a jump. Repeated -> fault.
        const Scalar jump = std::fabs(fb.position_rad - w.q_rad);
        const Scalar allowed = jump_rate_rad_ * static_cast<Scalar>(w.age) + jump_floor_rad_;
        if (!(jump <= allowed) || fb.reply.p_at_limit) {
          rec_.limit_flags |= LimitBit(LimitCode::kImplausibleSample);
          if (++w.jumps >= cfg_.jump_fault_count) {
            *value = fb.reply.p_at_limit ? fb.reply.p_rad : jump;
            *threshold = fb.reply.p_at_limit ? drives_.config().profile.position_rad.max : allowed;
            return fb.reply.p_at_limit ? FaultCode::kEncoderSaturated : FaultCode::kImplausibleJump;
          }
          w.last = fb.reply;
          continue;  // rejected: the previous sample stands
        }
        w.jumps = 0;
      }
      w.last = fb.reply;
      w.q_rad = fb.position_rad;
      w.dq_rad_s = fb.reply.v_rad_s;
      w.age = 0;
    }
    return FaultCode::kNone;
  }

  int RunningCycle(Frames* out) {
    if (stop_requested_) return BeginStop(FaultCode::kNone, -1, Scalar(0), Scalar(0), out);
    // Bus and timing.
    if (bus_.bus_off) return BeginStop(FaultCode::kBusOff, -1, Scalar(1), Scalar(0), out);
    if (bus_.bus_errors > 0) rec_.limit_flags |= LimitBit(LimitCode::kBusError);
    if (bus_.tx_full > 0) rec_.limit_flags |= LimitBit(LimitCode::kTxFull);
    if (bus_.overrun) rec_.limit_flags |= LimitBit(LimitCode::kOverrun);
    if (supervise_) {
      if (bus_error_run_.Update(bus_.bus_errors > 0, cfg_.bus_error_fault_periods)) {
        return BeginStop(FaultCode::kBusErrors, -1, static_cast<Scalar>(bus_error_run_.run),
                         static_cast<Scalar>(cfg_.bus_error_fault_periods), out);
      }
      if (tx_full_run_.Update(bus_.tx_full > 0, cfg_.tx_full_fault_periods)) {
        return BeginStop(FaultCode::kTxFull, -1, static_cast<Scalar>(tx_full_run_.run),
                         static_cast<Scalar>(cfg_.tx_full_fault_periods), out);
      }
      if (overrun_run_.Update(bus_.overrun, cfg_.overrun_fault_periods)) {
        return BeginStop(FaultCode::kOverruns, -1, static_cast<Scalar>(overrun_run_.run),
                         static_cast<Scalar>(cfg_.overrun_fault_periods), out);
      }
    }
    // Feedback.
    int joint = -1;
    Scalar value{};
    Scalar threshold{};
    const FaultCode fb = CheckFeedback(&joint, &value, &threshold);
    if (fb != FaultCode::kNone) return BeginStop(fb, joint, value, threshold, out);
    for (int i = 0; i < N; ++i) {
      rec_.q_rad(i) = watch_[static_cast<std::size_t>(i)].q_rad;
      rec_.dq_rad_s(i) = watch_[static_cast<std::size_t>(i)].dq_rad_s;
    }
    drives_.ClearFresh();
    if (hook_ != nullptr) hook_(hook_context_, k_, &rec_.q_rad, &rec_.dq_rad_s);
    // The state.
    for (int i = 0; i < N; ++i) {
      if (!std::isfinite(rec_.q_rad(i)) || !std::isfinite(rec_.dq_rad_s(i))) {
        return BeginStop(FaultCode::kNonFinite, i, std::isfinite(rec_.q_rad(i)) ? rec_.dq_rad_s(i) : rec_.q_rad(i),
                         Scalar(0), out);
      }
    }
    const auto& part = control_.partition();
    if (supervise_) {
      for (int a = 0; a < kM; ++a) {
        const int j = part.Act(a);
        if (!(std::fabs(rec_.q_rad(j)) <= cfg_.travel_limit_rad)) {
          return BeginStop(FaultCode::kTravelLimit, j, rec_.q_rad(j), cfg_.travel_limit_rad, out);
        }
        if (!(std::fabs(rec_.dq_rad_s(j)) < cfg_.dq_envelope_rad_s)) {
          return BeginStop(FaultCode::kOverspeed, j, rec_.dq_rad_s(j), cfg_.dq_envelope_rad_s, out);
        }
      }
    }
    // The law.
    const Scalar t_s = static_cast<Scalar>(k_) / timing_.rate_hz;
    const auto& o = control_.Step(t_s, rec_.q_rad, rec_.dq_rad_s, period_s_);
    rec_.control = o;
    rec_.k = k_;
    rec_.t_s = t_s;
    if (o.state == ControlState::kStopped) {
      switch (o.code) {
        case ErrorCode::kCouplingSingular:
          return BeginStop(FaultCode::kCouplingLost, -1, o.coupling_ratio, Scalar(0), out);
        case ErrorCode::kActuatedOverspeed:
          return BeginStop(FaultCode::kOverspeed, -1, Scalar(0), Scalar(0), out);
        default:
          return BeginStop(FaultCode::kNonFinite, -1, static_cast<Scalar>(o.code), Scalar(0), out);
      }
    }
    if (o.coupling_ratio < cfg_.coupling_warn_ratio) rec_.limit_flags |= LimitBit(LimitCode::kCouplingLow);
    if (supervise_ && coupling_run_.Update(o.coupling_ratio < cfg_.coupling_warn_ratio, cfg_.coupling_fault_periods)) {
      return BeginStop(FaultCode::kCouplingLost, -1, o.coupling_ratio, cfg_.coupling_warn_ratio, out);
    }
    // The command, clamped to the limit and to what the drive's frame can carry.
    const Scalar hi = torque_hi_Nm_;
    const Scalar lo = torque_lo_Nm_;
    rec_.command_Nm.setZero();
    bool clamped = o.torque_limited;
    for (int a = 0; a < kM; ++a) {
      const Scalar u = o.torque_Nm(a);
      const Scalar c = u > hi ? hi : (u < lo ? lo : u);
      clamped = clamped || c != u;
      rec_.command_Nm(part.Act(a)) = c;
    }
    rec_.drive_limited = clamped;
    if (clamped) rec_.limit_flags |= LimitBit(LimitCode::kTorqueClamped);
    if (supervise_ && torque_run_.Update(clamped, cfg_.torque_fault_periods)) {
      return BeginStop(FaultCode::kTorqueSaturated, -1, o.demand_Nm.cwiseAbs().maxCoeff(), hi, out);
    }
    SendTorques(out);
    if (timing_.run_steps >= 0 && k_ >= timing_.run_steps) stop_requested_ = true;  // the last step
    ++k_;
    return N;
  }

  // A safe-stop cycle that commands torque is a step too (the plant moves):
  // it gets the next k, and the reference there, for the log.
  void MarkStopStep() {
    if (!ran_) return;  // a stop from arming: no step of the run
    rec_.k = k_;
    rec_.t_s = static_cast<Scalar>(k_) / timing_.rate_hz;
    for (int j = 0; j < L; ++j) {
      rec_.control.reference[static_cast<std::size_t>(j)] =
          control_.references()[static_cast<std::size_t>(j)].Evaluate(rec_.t_s);
    }
    rec_.control.demand_Nm.setZero();
    rec_.control.torque_limited = false;
    ++k_;
  }

  void SendTorques(Frames* out) {
    // What the drive applies is the decoded 12-bit value: keep that, not
    // just the value sent, within the limit.
    const auto& range = drives_.config().profile.torque_Nm;
    for (int i = 0; i < N; ++i) {
      rec_.command_Nm(i) = range.WithinAfterQuantisation(rec_.command_Nm(i), torque_lo_Nm_, torque_hi_Nm_);
    }
    drives_.EncodeTorques(rec_.command_Nm, out);
    for (int i = 0; i < N; ++i) watch_[static_cast<std::size_t>(i)].command_Nm = rec_.command_Nm(i);
    rec_.sent_torque = true;
  }

  // Records the first fault only: what was raised, when, and the values.
  void NoteFault(FaultCode code, int joint, Scalar value, Scalar threshold) {
    if (code == FaultCode::kNone || fault_.code != FaultCode::kNone) return;
    fault_.code = code;
    fault_.cycle = rec_.cycle;
    fault_.k = state_ == NodeState::kRunning ? k_ : -1;
    fault_.joint = joint;
    fault_.value = value;
    fault_.threshold = threshold;
  }

  void Latch(FaultCode code, int joint, Scalar value, Scalar threshold) {
    NoteFault(code, joint, value, threshold);
    if (code != FaultCode::kNone) {
      state_ = NodeState::kFault;
      finished_ = true;
    }
  }

  // Enters safe stop for `why` (kNone: a normal stop) and runs its first cycle.
  int BeginStop(FaultCode why, int joint, Scalar value, Scalar threshold, Frames* out) {
    NoteFault(why, joint, value, threshold);
    const bool was_running = state_ == NodeState::kRunning;
    state_ = NodeState::kSafeStop;
    phase_ = 0;
    // Brake only from running, with supervision on, and when the reaction
    // allows it: braking needs only the actuated joints' feedback, so a
    // feedback fault on a passive joint's drive still brakes.
    bool passive_drive = false;
    for (int j = 0; j < L; ++j) passive_drive = passive_drive || control_.partition().Pas(j) == joint;
    const bool brake = why == FaultCode::kNone || ReactionOf(why) == Reaction::kSafeStop ||
                       (passive_drive && why != FaultCode::kNonFinite);
    stop_phase_ = (was_running && supervise_ && brake) ? StopPhase::kBrake : StopPhase::kZeroTorque;
    return SafeStopCycle(out);
  }

  int SafeStopCycle(Frames* out) {
    const auto& part = control_.partition();
    if (stop_phase_ == StopPhase::kBrake) {
      // Fresh, usable feedback is needed to brake; otherwise stop braking.
      bool usable = true;
      for (int a = 0; a < kM; ++a) {  // the actuated joints' drives
        DriveWatch& w = watch_[static_cast<std::size_t>(part.Act(a))];
        const DriveFeedback<Scalar>& fb = drives_.feedback(part.Act(a));
        if (fb.fresh && !fb.reply.v_at_limit) {
          w.missed = 0;
          w.q_rad = fb.position_rad;
          w.dq_rad_s = fb.reply.v_rad_s;
        } else if (++w.missed >= cfg_.feedback_timeout_periods || fb.reply.v_at_limit) {
          usable = false;
        }
      }
      drives_.ClearFresh();
      bool slow = true;
      rec_.command_Nm.setZero();
      for (int a = 0; a < kM && usable; ++a) {
        const int j = part.Act(a);
        const Scalar dq = watch_[static_cast<std::size_t>(j)].dq_rad_s;
        if (!std::isfinite(dq)) {
          usable = false;
          break;
        }
        rec_.q_rad(j) = watch_[static_cast<std::size_t>(j)].q_rad;
        rec_.dq_rad_s(j) = dq;
        slow = slow && std::fabs(dq) < cfg_.safestop_done_speed_rad_s;
        const Scalar m = brake_max_Nm_;
        const Scalar t = -cfg_.safestop_kd_Nms * dq;
        rec_.command_Nm(j) = t > m ? m : (t < -m ? -m : t);
      }
      if (usable && !slow && phase_++ < cfg_.safestop_timeout_periods) {
        MarkStopStep();
        SendTorques(out);
        return N;
      }
      stop_phase_ = StopPhase::kZeroTorque;
    }
    if (stop_phase_ == StopPhase::kZeroTorque) {
      rec_.command_Nm.setZero();
      MarkStopStep();
      SendTorques(out);
      stop_phase_ = StopPhase::kExit;
      return N;
    }
    drives_.EncodeSpecial(mit::Special::kExitMotorMode, out);
    finished_ = true;
    state_ = fault_.code == FaultCode::kNone ? NodeState::kDisabled : NodeState::kFault;
    return N;
  }

  struct DriveWatch {
    mit::Reply<Scalar> last{};  // the previous accepted or rejected reply (staleness)
    Scalar q_rad{};             // the state in use
    Scalar dq_rad_s{};
    Scalar command_Nm{};        // the last torque sent to this drive
    std::uint32_t missed = 0;
    std::uint32_t jumps = 0;
    std::uint32_t age = 0;      // periods since the sample in use was accepted
    Persistence stale{};
  };

  Drives drives_{};
  ControlStep<Scalar, N, L> control_{};
  NodeTiming<Scalar> timing_{};
  SupervisorConfig<Scalar> cfg_{};
  Record rec_{};
  std::array<DriveWatch, N> watch_{};
  FaultRecord<Scalar> fault_{};
  BusReport bus_{};
  Persistence torque_run_{};
  Persistence coupling_run_{};
  Persistence overrun_run_{};
  Persistence bus_error_run_{};
  Persistence tx_full_run_{};
  MeasureHook hook_ = nullptr;
  void* hook_context_ = nullptr;
  Scalar period_s_{Scalar(0.001)};
  Scalar jump_rate_rad_{};
  Scalar jump_floor_rad_{};
  Scalar torque_hi_Nm_{};  // command bounds (Init)
  Scalar torque_lo_Nm_{};
  Scalar brake_max_Nm_{};  // |braking torque| bound (Init)
  NodeState state_ = NodeState::kDisabled;
  StopPhase stop_phase_ = StopPhase::kZeroTorque;
  std::uint64_t cycle_ = 0;
  std::uint32_t phase_ = 0;
  std::uint32_t pending_flags_ = 0;
  std::int64_t k_ = 0;
  bool stop_requested_ = false;
  bool finished_ = false;
  bool ran_ = false;
  bool supervise_ = true;
  bool initialised_ = false;
};

}  // namespace fw
