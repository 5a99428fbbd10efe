// The firmware's prediction before arming (fw/arming_prediction.hpp) for a
// scenario, on the host: from the scenario's initial state, with the
// firmware part's model, law, references and limits, over a horizon, in
// float (as the MCU runs it) or double (as agat-fw does). The sweeps use it
// to count the prediction's false refusals and false accepts against the
// simulator (sim/prediction_sweeps.sh, docs/results.md "Predicting the
// internal dynamics before arming").
#pragma once

#include <optional>
#include <string>

#include "fw/error_code.hpp"
#include "sim/scenario.hpp"

namespace sim {

enum class PredictScalar { kFloat, kDouble };

struct PredictionResult {
  bool refused = false;
  double t_s = 0.0;   // refused: the predicted time of the escape (or of the law's refusal) after the first torque
  int joint = -1;     // refused on the envelope: the actuated joint, zero-based; -1 otherwise
  fw::ErrorCode cause = fw::ErrorCode::kOk;  // predicted_escape, or the law's refusal code
  double max_abs_dq_act_rad_s = 0.0;         // the largest predicted actuated |dq|
  double max_divergence_rad = 0.0;           // with a shadow: the largest |q - q_shadow| as angles (+inf: lost)
  long steps = 0;                            // model steps taken
};

// Every actuated joint's envelope is envelope_rad_s (e.g. the scenario's
// limits.dq_envelope_rad_s, as the direct loop's classification uses, or
// the node's fw::NodeConfig::EnvelopeOf); the torque is clamped to
// +-supervisor.torque_limit_Nm (the control step's clamp). No free-motion
// steps: the run's first torque is at the initial state, as in `agat-sim run`.
// Throws std::runtime_error when the control step refuses the scenario.
// substeps: RK4 steps per control period (fw::ArmingPrediction::Init).
// shadow: fw::ArmingPrediction::SetShadow's offsets and divergence bound
// (divergence_rad 0: off; +inf: max_divergence_rad measured, never refused);
// none: the scenario's supervisor.predict_shadow_q_rad, _dq_rad_s and
// predict_divergence_rad, as the node takes them.
struct PredictShadow {
  double q_offset_rad = 0.0;
  double dq_offset_rad_s = 0.0;
  double divergence_rad = 0.0;
};
PredictionResult Predict(const Scenario& s, double horizon_s, double envelope_rad_s,
                         PredictScalar scalar = PredictScalar::kFloat, int substeps = 1,
                         const std::optional<PredictShadow>& shadow = std::nullopt);

// The firmware's model of link `joint` (zero-based) made `factor` times as
// heavy: its mass and its inertia about the hinge (a uniform rod's I = m l^2 / 3
// scales with m); the plant (s->links) is unchanged. Throws
// std::invalid_argument for a joint the model lacks or a factor <= 0.
void ScaleModelMass(Scenario* s, int joint, double factor);

}  // namespace sim
