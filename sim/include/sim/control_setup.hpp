// The control step configured from a scenario file: one function, used by
// the simulator's direct loop, the in-process SIL and agat-fw, so that all
// three run the same step with the same parameters.
#pragma once

#include <array>

#include "fw/control_step.hpp"
#include "sim/plant.hpp"
#include "sim/scenario.hpp"

namespace sim {

template <int N, int L>
fw::ErrorCode InitControlStep(const Scenario& s, fw::ControlStep<double, N, L>* control) {
  std::array<int, L> passive{};
  std::array<fw::AgatGains<double>, L> gains{};
  std::array<fw::Reference<double>, L> refs{};
  for (int j = 0; j < L; ++j) {
    passive[static_cast<std::size_t>(j)] = s.passive[static_cast<std::size_t>(j)];
    gains[static_cast<std::size_t>(j)] = s.gains[static_cast<std::size_t>(j)];
    refs[static_cast<std::size_t>(j)] = s.references[static_cast<std::size_t>(j)];
  }
  fw::ControlLimits<double> limits;
  limits.torque_Nm = s.torque_limit_Nm;
  limits.dq_act_rad_s = s.dq1_limit_rad_s;
  limits.supervise = s.supervisor;
  return control->Init(ChainParamsOf<N>(s), passive, gains, refs, limits);
}

}  // namespace sim
