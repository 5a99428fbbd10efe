// The arming pose check, before the first torque (firmware node, arming):
// on the replies to enter motor mode, every |dq| below arm_max_speed_rad_s
// (218 arm_speed), every actuated |q| within travel_limit_rad (219
// arm_travel), and the coupling ratio at the start pose at least
// arm_min_coupling_ratio (220 arm_coupling). The verdict names the joint,
// the value and the bound. Platform-free, no allocation.
#pragma once

#include <Eigen/Core>
#include <cmath>

#include "fw/control_step.hpp"
#include "fw/supervisor.hpp"

namespace fw {

template <typename Scalar>
struct ArmVerdict {
  FaultCode code = FaultCode::kNone;  // kNone: the pose is plausible
  int joint = -1;                     // zero-based, -1 when not about one joint
  Scalar value{};
  Scalar threshold{};
};

// `control` gives the coupling at the start pose (ControlStep::CouplingRatioAt;
// for chains a Step, whose output it overwrites).
template <typename Scalar, int N, int L, typename Drives>
ArmVerdict<Scalar> CheckArmingPose(const Drives& drives, ControlStep<Scalar, N, L>& control,
                                   const SupervisorConfig<Scalar>& cfg, Scalar period_s) {
  Eigen::Matrix<Scalar, N, 1> q;
  Eigen::Matrix<Scalar, N, 1> dq;
  drives.State(&q, &dq);
  for (int i = 0; i < N; ++i) {
    if (!(std::fabs(dq(i)) < cfg.arm_max_speed_rad_s)) return {FaultCode::kArmSpeed, i, dq(i), cfg.arm_max_speed_rad_s};
  }
  const auto& part = control.partition();
  for (int a = 0; a < N - L; ++a) {
    const int j = part.Act(a);
    if (!(std::fabs(q(j)) <= cfg.travel_limit_rad)) return {FaultCode::kArmTravel, j, q(j), cfg.travel_limit_rad};
  }
  // The coupling where the run starts (a state the law refuses counts as none).
  const Scalar ratio = control.CouplingRatioAt(Scalar(0), q, dq, period_s);
  if (!(ratio >= cfg.arm_min_coupling_ratio)) {
    return {FaultCode::kArmCoupling, L == 1 ? part.Pas(0) : -1, ratio, cfg.arm_min_coupling_ratio};
  }
  return {};
}

}  // namespace fw
