// The MCU image's firmware node: the seed's pendubot 1 with the fig. 3
// gains (firmware/mcu/pil_cases.hpp), stabilising q2 at 0, at 1 kHz, with
// the supervisor's defaults, an AK80-6 per joint and a 12 N m torque limit.
// Shared by the image (float, firmware/mcu/watchdog_boot.cpp) and by the
// host's checks (double: tests/pil/pil_watchdog_check.cpp,
// tests/test_mcu_watchdog.cpp), so the two cannot drift apart.
#pragma once

#include <array>

#include "fw/chain_model.hpp"
#include "fw/control_step.hpp"
#include "fw/error_code.hpp"
#include "fw/firmware_node.hpp"
#include "fw/pendubot_model.hpp"
#include "fw/reference.hpp"
#include "fw/supervisor.hpp"
#include "pil_cases.hpp"

namespace mcu {

template <typename Scalar>
using BoardNode = fw::FirmwareNode<Scalar, 2, 1>;

inline constexpr float kBoardRate_Hz = 1000.0f;
inline constexpr float kBoardTorqueLimit_Nm = 12.0f;
inline constexpr float kBoardVelocityEnvelope_rad_s = 20.25f;  // 0.9 x the AK80-6's 22.5 rad/s
// The IWDG's timeout: ten control periods at the fastest LSI.
inline constexpr unsigned kBoardWatchdogMinTimeout_us = 10000u;

template <typename Scalar>
fw::ErrorCode InitBoardNode(BoardNode<Scalar>* node) {
  const auto params = fw::ChainFromPendubot(fw::PendubotParams<Scalar>::UniformRods(
      static_cast<Scalar>(pil::kM1_kg), static_cast<Scalar>(pil::kM2_kg), static_cast<Scalar>(pil::kL1_m),
      static_cast<Scalar>(pil::kL2_m)));
  fw::AgatGains<Scalar> gains;
  gains.Kp = static_cast<Scalar>(pil::kKp);
  gains.c1 = static_cast<Scalar>(pil::kC1);
  gains.c2 = static_cast<Scalar>(pil::kC2);
  gains.Fd1 = static_cast<Scalar>(pil::kFd1);
  gains.Fd2 = static_cast<Scalar>(pil::kFd2);
  fw::ControlLimits<Scalar> limits;
  limits.torque_Nm = static_cast<Scalar>(kBoardTorqueLimit_Nm);
  limits.dq_act_rad_s = static_cast<Scalar>(kBoardVelocityEnvelope_rad_s);
  fw::ControlStep<Scalar, 2, 1> control;
  fw::ErrorCode code = control.Init(params, std::array<int, 1>{1}, std::array<fw::AgatGains<Scalar>, 1>{gains},
                                    std::array<fw::Reference<Scalar>, 1>{fw::Reference<Scalar>::Constant(Scalar(0))},
                                    limits, static_cast<Scalar>(pil::kMinCouplingRatio));
  if (code != fw::ErrorCode::kOk) return code;
  fw::SupervisorConfig<Scalar> sup;
  sup.torque_limit_Nm = static_cast<Scalar>(kBoardTorqueLimit_Nm);
  sup.dq_envelope_rad_s = static_cast<Scalar>(kBoardVelocityEnvelope_rad_s);
  fw::NodeTiming<Scalar> timing;
  timing.rate_hz = static_cast<Scalar>(kBoardRate_Hz);
  return node->Init(control, fw::MitDriveConfig<Scalar, 2>{}, timing, sup);
}

}  // namespace mcu
