// Basin maps: the scenario run over a grid of two quantities, each cell
// classified. Cells run on a pool of threads; each cell's result depends on
// its inputs only, so the map does not depend on the number of threads.
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "sim/prediction.hpp"
#include "sim/runner.hpp"
#include "sim/scenario.hpp"

namespace sim {

struct GridAxis {
  std::string quantity;  // q1, dq1, q2, dq2 (initial state), rate, phase (reference), Kp,
                         // ref_value, ref_rate, ref_amplitude, ref_frequency (SetReferenceQuantity)
  double lo = 0.0;
  double hi = 0.0;
  int n = 1;
  double Value(int i) const { return n == 1 ? lo : lo + (hi - lo) * i / (n - 1); }
};

// "NAME=LO:HI:N", e.g. "q2=-3.1416:3.1416:41". Throws std::invalid_argument.
GridAxis ParseGridAxis(const std::string& spec);

// Sets one sweep quantity in a scenario. Throws std::invalid_argument.
void SetQuantity(Scenario* s, const std::string& quantity, double value);

// The reference sweeps (sim/src/sweep_reference.cpp): ref_value makes the
// reference the constant v, ref_rate a rotation at v rad/s (phase kept from a
// rotation, else 0), ref_amplitude / ref_frequency a sine (offset kept from a
// sine, else 0) with that amplitude [rad] / frequency [Hz]. Each then puts the
// start on the reference at rest: q_passive(0) = q_ref(0), every dq(0) = 0.
// Returns false for any other quantity.
bool SetReferenceQuantity(Scenario* s, const std::string& quantity, double value);

enum class CellClass { kTracked = 0, kNotConverged = 1, kEscaped = 2, kTorqueBound = 3, kFaulted = 4 };
const char* CellClassName(CellClass c);

// escaped: the shoulder got away (|dq1| > 50 rad/s, or the overspeed stop)
//   before any other fault; faulted: another fault (lost coupling,
//   non-finite torque) first, or the plant diverged without an escape;
// then escaped again if |dq1| ever exceeded a finite limit; torque-bound:
// the law demanded more than the torque limit; tracked: converged (|e| <
// 0.01 rad to the end); else not converged.
CellClass Classify(const Scenario& s, const RunResult& r);

struct Cell {
  double x = 0.0;
  double y = 0.0;
  CellClass cls = CellClass::kNotConverged;
  RunResult result;
  bool predicted = false;       // the prediction before arming was run for this cell
  PredictionResult prediction;  // (agat-sim sweep --predict)
};

// The prediction before arming for every cell (from the cell's initial
// state, with the cell's firmware part): sim::Predict.
struct SweepPrediction {
  double horizon_s = 0.0;
  double envelope_rad_s = 0.0;
  PredictScalar scalar = PredictScalar::kFloat;
  int substeps = 1;  // RK4 steps per control period in the prediction
  std::optional<PredictShadow> shadow;  // none: the scenario's supervisor keys (the node's)
};

// Every cell's initial state moved by the same amount in every joint, after
// the grid has set it (the simulator and the prediction both start there):
// e.g. one LSB of the drives' codes, to see whether a cell's label is a
// property of its start at the sensing's resolution (docs/results.md).
struct StartShift {
  double q_rad = 0.0;
  double dq_rad_s = 0.0;
};

// Runs every cell (x-major: cell index = ix * ny + iy). progress(done, total)
// is called from the calling thread about twice a second and at the end.
// With `predict`, each cell's prediction too.
std::vector<Cell> Sweep(const Scenario& base, const GridAxis& x, const GridAxis& y, int threads,
                        const std::function<void(long, long)>& progress, const SweepPrediction* predict = nullptr,
                        const StartShift& shift = StartShift{});

// The sweep as CSV text (header x,y,class,final_abs_e,t_converge_s,
// max_abs_u1_Nm,max_abs_dq1_rad_s,t_escape_s,stop,t_envelope_s; the last:
// first time |dq_act| left the envelope limits.dq_envelope_rad_s, empty if
// never or if the envelope is infinite). Cells with a prediction add the
// columns predict (accept / refuse), predict_t_s, predict_joint (one-based,
// empty when not about one joint), predict_cause and predict_divergence_rad
// (the largest |q - q_shadow| over the prediction, 0 without a shadow, inf
// once the shadow is lost).
std::string SweepCsv(const std::vector<Cell>& cells);

}  // namespace sim
