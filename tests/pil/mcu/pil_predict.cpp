// agat-pil-predict: the prediction before arming (fw/arming_prediction.hpp)
// in float on the Cortex-M4F, for its instruction count
// (tests/pil/count_instructions.sh with this image: pil_prediction_instruction_count).
//
// The seed's pendubot 1 with the fig. 3 gains (the PIL table's plant,
// pil_cases.hpp) through fw::ControlStep<float, 2, 1> and
// fw::ArmingPrediction<float, 2, 1>, at 1 kHz with the AK80-6 envelope
// (20.25 rad/s) and torque bound (12 N m): two whole predictions, each
// bracketed by AgatPilMarkBegin/End, from the state of seed-fig3-stabilise
// (q = (0, -pi/2), dq = (-1, 2), reference 0, which tracks and is accepted):
//   case 0: horizon 0.1 s (100 model steps), case 1: horizon 1 s (1000).
// Prints, through semihosting, one line per case and then "done":
//   predict <index> <steps> <accept|refuse> <t_s> <max |dq1|>
// Exit status 0 when both were accepted, 1 otherwise, 2 on a trap.
#include <cstddef>
#include <cstdint>

#include "decimal_format.hpp"
#include "fw/arming_prediction.hpp"
#include "fw/control_step.hpp"
#include "fw/error_code.hpp"
#include "fw/reference.hpp"
#include "pil_cases.hpp"
#include "semihosting.hpp"

extern "C" {
__attribute__((noinline, used)) void AgatPilMarkBegin() { asm volatile("" ::: "memory"); }
__attribute__((noinline, used)) void AgatPilMarkEnd() { asm volatile("" ::: "memory"); }
}

namespace {

using Line = mcu::TextLine<96>;
using Predictor = fw::ArmingPrediction<float, 2, 1>;
using Vec2 = Predictor::VecN;

// Static: no large objects on the stack.
fw::ControlStep<float, 2, 1> g_control;
std::array<fw::ReferenceClock<float>, 1> g_clocks;
Predictor g_predict;

__attribute__((noinline)) const fw::PredictionVerdict<float>& RunCase(std::int64_t steps) {
  const Vec2 q(0.0f, -1.5707964f);
  const Vec2 dq(-1.0f, 2.0f);
  const Vec2 hi(12.0f, 12.0f);
  const Vec2 lo(-12.0f, -12.0f);
  const Vec2 envelope(20.25f, 20.25f);
  AgatPilMarkBegin();
  const auto& v = g_predict.Run(&g_control, g_clocks, q, dq, lo, hi, envelope, 0.001f, steps);
  AgatPilMarkEnd();
  return v;
}

}  // namespace

int main() {
  mcu::SemihostWrite0("# agat-pil-predict: fw::ArmingPrediction<float, 2, 1> on Cortex-M4F\n");
  fw::ChainParams<float, 2> params;
  params.links[0] = fw::LinkParams<float>::UniformRod(mcu::pil::kM1_kg, mcu::pil::kL1_m);
  params.links[1] = fw::LinkParams<float>::UniformRod(mcu::pil::kM2_kg, mcu::pil::kL2_m);
  std::array<fw::AgatGains<float>, 1> gains{};
  gains[0] = {mcu::pil::kKp, mcu::pil::kC1, mcu::pil::kC2, mcu::pil::kFd1, mcu::pil::kFd2};
  const std::array<fw::Reference<float>, 1> refs{fw::Reference<float>::Constant(0.0f)};
  fw::ControlLimits<float> limits;
  limits.torque_Nm = 12.0f;
  const std::array<int, 1> passive{1};
  if (g_control.Init(params, passive, gains, refs, limits, 1e-6f) != fw::ErrorCode::kOk ||
      g_clocks[0].Init(refs[0], 1000.0f) != fw::ErrorCode::kOk) {
    mcu::SemihostWrite0("error init\n");
    return 1;
  }
  g_predict.Init(params);
  const std::int64_t horizons[] = {100, 1000};
  int refused = 0;
  for (std::size_t i = 0; i < 2; ++i) {
    const auto& v = RunCase(horizons[i]);
    const bool accepted = v.state == fw::PredictionState::kAccepted;
    refused += accepted ? 0 : 1;
    Line line;
    line.Append("predict ").AppendInt(static_cast<std::int32_t>(i)).Append(" ")
        .AppendInt(static_cast<std::int32_t>(v.steps_done)).Append(accepted ? " accept " : " refuse ")
        .AppendFloat(v.t_s, 6).Append(" ").AppendFloat(v.max_abs_dq_act_rad_s, 6).Append("\n");
    mcu::SemihostWrite0(line.c_str());
  }
  mcu::SemihostWrite0("done\n");
  return refused == 0 ? 0 : 1;
}
