// Stable numeric error codes of the firmware core.
//
// Codes never change meaning once shipped. Ranges:
//   0        ok
//   1..19    physical parameters (model)
//   20..39   law gains
//   40..59   law evaluation / configuration
//   60..79   reference generators
//   80..99   control step (interim supervision until the supervisor lands)
//   100..119 drives and the firmware node (arming, feedback)
//   120..139 the board's peripherals (firmware/mcu: the watchdog)
#pragma once

#include <cstdint>

namespace fw {

enum class ErrorCode : std::uint16_t {
  kOk = 0,

  // Physical parameters.
  kMassNotPositive = 1,       // m_i <= 0 or not finite
  kLengthNotPositive = 2,     // l_i <= 0 or not finite
  kComOutsideLink = 3,        // not 0 < lc_i <= l_i
  kInertiaTooSmall = 4,       // I_i (about the hinge) < m_i lc_i^2
  kGravityInvalid = 5,        // g < 0 or not finite
  kFrictionInvalid = 6,       // b_i < 0, fc_i < 0, or not finite
  kCoulombWidthInvalid = 7,   // smoothing width eps <= 0 or not finite

  // Gains.
  kKpNotPositive = 20,        // Kp <= 0 or not finite
  kPotentialNotPositive = 21, // c1 + c2 <= 0 or not finite
  kDampingNotNegative = 22,   // fd = tr(Fd)/2 >= 0 or not finite

  // Law.
  kCouplingSingular = 40,     // |M21| (or sigma_min(M21)) below epsilon
  kTooFewActuated = 41,       // m < l: Theorem 2 needs m >= l
  kPassiveSetInvalid = 42,    // passive joint index out of range or repeated
  kNonFiniteInput = 43,       // NaN/Inf in the state or the reference
  kNonFiniteOutput = 44,      // NaN/Inf in the computed torque
  kNotInitialised = 45,       // law used before a successful Init()

  // Reference.
  kReferenceInvalid = 60,     // a non-finite or out-of-range reference parameter

  // Control step.
  kActuatedOverspeed = 80,    // |dq| of an actuated joint above the velocity envelope
  kPeriodInvalid = 81,        // period_s <= 0 or not finite
  kLimitInvalid = 82,         // a torque or velocity limit <= 0 or NaN

  // Drives and the firmware node. 100..102 were the node's first timeouts;
  // they are superseded by the supervisor's fw::FaultCode (200..) and are no
  // longer raised, but keep their numbers.
  kArmTimeout = 100,          // (reserved) see FaultCode::kArmTimeout
  kArmFeedbackInvalid = 101,  // (reserved) see FaultCode::kArmStateInvalid
  kFeedbackTimeout = 102,     // (reserved) see FaultCode::kFeedbackTimeout
  kDriveConfigInvalid = 103,  // motor ids repeated / out of range, or a bad drive range
  kNodeConfigInvalid = 104,   // a timeout of zero periods, or a bad rate

  // The board (firmware/mcu).
  kWatchdogTimeoutInvalid = 120,  // a watchdog timeout the IWDG cannot guarantee over the LSI's range
  kWatchdogUpdateTimeout = 121,   // IWDG_SR still busy (PVU/RVU) after the allowed polls
};

// A short, stable, human-readable name ("kMassNotPositive" -> "mass_not_positive").
constexpr const char* ErrorName(ErrorCode code) {
  switch (code) {
    case ErrorCode::kOk: return "ok";
    case ErrorCode::kMassNotPositive: return "mass_not_positive";
    case ErrorCode::kLengthNotPositive: return "length_not_positive";
    case ErrorCode::kComOutsideLink: return "com_outside_link";
    case ErrorCode::kInertiaTooSmall: return "inertia_too_small";
    case ErrorCode::kGravityInvalid: return "gravity_invalid";
    case ErrorCode::kFrictionInvalid: return "friction_invalid";
    case ErrorCode::kCoulombWidthInvalid: return "coulomb_width_invalid";
    case ErrorCode::kKpNotPositive: return "kp_not_positive";
    case ErrorCode::kPotentialNotPositive: return "potential_not_positive";
    case ErrorCode::kDampingNotNegative: return "damping_not_negative";
    case ErrorCode::kCouplingSingular: return "coupling_singular";
    case ErrorCode::kTooFewActuated: return "too_few_actuated";
    case ErrorCode::kPassiveSetInvalid: return "passive_set_invalid";
    case ErrorCode::kNonFiniteInput: return "non_finite_input";
    case ErrorCode::kNonFiniteOutput: return "non_finite_output";
    case ErrorCode::kNotInitialised: return "not_initialised";
    case ErrorCode::kReferenceInvalid: return "reference_invalid";
    case ErrorCode::kActuatedOverspeed: return "actuated_overspeed";
    case ErrorCode::kPeriodInvalid: return "period_invalid";
    case ErrorCode::kLimitInvalid: return "limit_invalid";
    case ErrorCode::kArmTimeout: return "arm_timeout";
    case ErrorCode::kArmFeedbackInvalid: return "arm_feedback_invalid";
    case ErrorCode::kFeedbackTimeout: return "feedback_timeout";
    case ErrorCode::kDriveConfigInvalid: return "drive_config_invalid";
    case ErrorCode::kNodeConfigInvalid: return "node_config_invalid";
    case ErrorCode::kWatchdogTimeoutInvalid: return "watchdog_timeout_invalid";
    case ErrorCode::kWatchdogUpdateTimeout: return "watchdog_update_timeout";
  }
  return "unknown";
}

}  // namespace fw
