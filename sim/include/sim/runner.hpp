// The closed-loop runner: the firmware's control step at loop.rate_hz
// against the plant (true dynamics, fixed-step RK4 with `substeps` per
// period), zero-order hold on the torque, loop.delay_steps periods of
// actuation delay, ideal or drive sensing (quantisation, wrap, noise).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "sim/scenario.hpp"
#include "sim/summary.hpp"

namespace sim {

// Receives the trajectory, one row per controller step.
class RowSink {
 public:
  virtual ~RowSink() = default;
  virtual void Header(const std::vector<std::string>& columns) = 0;
  // values: one per column but the last ("state"), which is `state`.
  virtual void Row(const double* values, int count, const char* state) = 0;
};

struct RunResult {
  SummaryAccumulator summary;
  std::vector<FaultEvent> faults;
  std::string stop_reason;       // "duration", "plant_non_finite"
  std::string transport = "direct";  // "direct", "inproc" (bus SIL), "joined-logs" (two processes)
  std::string final_state;       // the control step's state at the end
  long steps = 0;                // controller periods simulated
  long torque_limited_steps = 0; // periods in which the demand was clamped
  double max_abs_demand_Nm = 0.0;  // the law's largest demand, before clamping
};

// The columns of the trajectory CSV for this scenario.
std::vector<std::string> TrajectoryColumns(const Scenario& s);

// Runs the scenario; `sink` may be null (summary only).
RunResult Run(const Scenario& s, RowSink* sink);

// "N links, passive {...}" combinations this build supports.
std::string SupportedChains();

}  // namespace sim
