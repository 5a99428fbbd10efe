// The drives of a chain, one MIT/AK drive per joint (SPEC section 6): the
// device layer between the CAN frames and the control step.
//
// Joint i (zero-based) is driven by the drive with motor id `motor_id[i]`.
// An actuated joint's drive runs in torque mode (kp = kd = 0, t_ff = u); a
// passive joint's drive is commanded with zero torque and read as that
// joint's encoder. For the pendubot: motor 1 = shoulder, motor 2 = elbow.
//
// Frames in: Receive() classifies each frame and keeps only well-formed
// replies from known motors as feedback. Everything else is counted and
// ignored: it never refreshes feedback. Frames out: Encode*() fill an array
// of N frames (one per drive, in joint order); the caller sends them.
//
// No I/O, no heap, no exceptions: the same code runs on the MCU.
// Another drive protocol (ODrive CANSimple, moteus) is a second class with
// the same members; the node above is templated on it.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cmath>
#include <cstdint>

#include "fw/can_frame.hpp"
#include "fw/drive_quantization.hpp"
#include "fw/error_code.hpp"
#include "fw/mit_protocol.hpp"

namespace fw {

template <typename Scalar, int N>
struct MitDriveConfig {
  std::array<std::uint8_t, N> motor_id{};  // per joint; default 1..N
  std::uint32_t master_id = 0;             // the ID the drives reply on
  DriveProfile<Scalar> profile = DriveProfile<Scalar>::Ak80_6();

  MitDriveConfig() {
    for (int i = 0; i < N; ++i) motor_id[static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(i + 1);
  }
};

// What a received frame was (stable codes, also used in logs).
enum class RxKind : std::uint8_t {
  kFeedback = 0,      // a reply from one of our drives: used
  kWrongLength = 1,   // on the master ID but not 6 bytes: ignored
  kForeignId = 2,     // an ID we do not listen to: ignored
  kUnknownMotor = 3,  // a reply naming a motor id that is not ours: ignored
};

struct RxCounters {
  std::uint32_t feedback = 0;
  std::uint32_t wrong_length = 0;
  std::uint32_t foreign_id = 0;
  std::uint32_t unknown_motor = 0;
};

template <typename Scalar>
struct DriveFeedback {
  mit::Reply<Scalar> reply{};   // the last reply, decoded
  Scalar position_rad{};        // unwrapped (continuous) position
  std::uint32_t count = 0;      // replies received so far
  bool fresh = false;           // a reply arrived since the last ClearFresh()
  bool at_limit = false;        // the last reply's position or velocity was at an encoding limit
};

template <typename Scalar, int N>
class MitDriveSet {
 public:
  using VecN = Eigen::Matrix<Scalar, N, 1>;
  using Config = MitDriveConfig<Scalar, N>;

  // Checks the ids (distinct, 1..127 and not the master id) and the ranges.
  ErrorCode Init(const Config& config) {
    for (int i = 0; i < N; ++i) {
      const std::uint8_t id = config.motor_id[static_cast<std::size_t>(i)];
      if (id == 0 || id > 0x7F || id == config.master_id) return ErrorCode::kDriveConfigInvalid;
      for (int j = 0; j < i; ++j) {
        if (config.motor_id[static_cast<std::size_t>(j)] == id) return ErrorCode::kDriveConfigInvalid;
      }
    }
    if (config.master_id > 0x7FF) return ErrorCode::kDriveConfigInvalid;
    const DriveProfile<Scalar>& p = config.profile;
    const DriveField<Scalar>* fields[] = {&p.position_rad, &p.velocity_rad_s, &p.torque_Nm, &p.kp, &p.kd};
    for (const DriveField<Scalar>* f : fields) {
      if (!(f->max > f->min) || !std::isfinite(f->min) || !std::isfinite(f->max)) {
        return ErrorCode::kDriveConfigInvalid;
      }
    }
    config_ = config;
    for (auto& fb : feedback_) fb = DriveFeedback<Scalar>{};
    for (auto& u : unwrap_) u = PositionUnwrapper<Scalar>(config.profile.position_rad.Span());
    counters_ = RxCounters{};
    return ErrorCode::kOk;
  }

  const Config& config() const { return config_; }
  const RxCounters& counters() const { return counters_; }
  const DriveFeedback<Scalar>& feedback(int joint) const { return feedback_[static_cast<std::size_t>(joint)]; }

  // Classifies one received frame; a reply from one of our drives updates
  // that joint's feedback (and unwraps its position).
  RxKind Receive(const CanFrame& f) {
    if (f.id != config_.master_id) {
      ++counters_.foreign_id;
      return RxKind::kForeignId;
    }
    mit::Reply<Scalar> r;
    if (mit::DecodeReply(f, config_.master_id, config_.profile, &r) != mit::DecodeStatus::kOk) {
      ++counters_.wrong_length;
      return RxKind::kWrongLength;
    }
    const int joint = JointOf(r.motor_id);
    if (joint < 0) {
      ++counters_.unknown_motor;
      return RxKind::kUnknownMotor;
    }
    auto& fb = feedback_[static_cast<std::size_t>(joint)];
    fb.reply = r;
    fb.position_rad = unwrap_[static_cast<std::size_t>(joint)].Update(r.p_rad);
    // Position or velocity at an encoding limit: the true value may be beyond
    // it. (A torque at its limit is what a saturated command looks like; it
    // is reported in reply.t_at_limit but is not a sensing problem.)
    fb.at_limit = r.p_at_limit || r.v_at_limit;
    fb.fresh = true;
    ++fb.count;
    ++counters_.feedback;
    return RxKind::kFeedback;
  }

  bool AllFresh() const {
    for (const auto& fb : feedback_) {
      if (!fb.fresh) return false;
    }
    return true;
  }
  bool AnyAtLimit() const {
    for (const auto& fb : feedback_) {
      if (fb.at_limit) return true;
    }
    return false;
  }
  void ClearFresh() {
    for (auto& fb : feedback_) fb.fresh = false;
  }

  // The joint state from the latest replies.
  void State(VecN* q_rad, VecN* dq_rad_s) const {
    for (int i = 0; i < N; ++i) {
      (*q_rad)(i) = feedback_[static_cast<std::size_t>(i)].position_rad;
      (*dq_rad_s)(i) = feedback_[static_cast<std::size_t>(i)].reply.v_rad_s;
    }
  }

  // One torque-mode command per drive (kp = kd = 0). A passive joint's
  // entry must be zero; the encoder clamps to the drive's range.
  void EncodeTorques(const VecN& torque_Nm, std::array<CanFrame, N>* out) const {
    for (int i = 0; i < N; ++i) {
      (*out)[static_cast<std::size_t>(i)] =
          mit::EncodeCommand(MotorId(i), mit::TorqueCommand<Scalar>(torque_Nm(i)), config_.profile);
    }
  }
  void EncodeSpecial(mit::Special what, std::array<CanFrame, N>* out) const {
    for (int i = 0; i < N; ++i) (*out)[static_cast<std::size_t>(i)] = mit::EncodeSpecial(MotorId(i), what);
  }

  std::uint8_t MotorId(int joint) const { return config_.motor_id[static_cast<std::size_t>(joint)]; }
  int JointOf(std::uint8_t motor_id) const {
    for (int i = 0; i < N; ++i) {
      if (config_.motor_id[static_cast<std::size_t>(i)] == motor_id) return i;
    }
    return -1;
  }

 private:
  Config config_{};
  std::array<DriveFeedback<Scalar>, N> feedback_{};
  std::array<PositionUnwrapper<Scalar>, N> unwrap_{};
  RxCounters counters_{};
};

}  // namespace fw
