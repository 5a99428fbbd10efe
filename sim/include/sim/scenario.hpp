// A scenario file (SPEC section 4): the one format for the simulator, the
// SIL nodes and the tests. LoadScenario() validates everything and throws
// ScenarioError with one message that names the file and the key.
#pragma once

#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "fw/agat_law.hpp"
#include "fw/chain_model.hpp"
#include "fw/reference.hpp"
#include "fw/supervisor.hpp"
#include "sim/fault_injection.hpp"

namespace sim {

class ScenarioError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

enum class SensingKind { kIdeal, kDrive };

struct SensingSpec {
  SensingKind kind = SensingKind::kIdeal;
  double noise_q_rad = 0.0;     // Gaussian, standard deviation, added before quantisation
  double noise_dq_rad_s = 0.0;
  std::uint64_t seed = 1;
};

struct Scenario {
  std::string name;
  std::string description;
  std::string path;             // where it was read from ("" if from text)
  bool pendubot_format = true;  // plant given as {m1, m2, l1, l2, ...}

  std::vector<fw::LinkParams<double>> links;
  double g_m_s2 = 9.8;
  double coulomb_width_rad_s = 0.01;
  std::vector<int> passive;     // zero-based joint indices

  std::vector<double> q0_rad;
  std::vector<double> dq0_rad_s;
  std::vector<fw::Reference<double>> references;  // one per passive joint
  std::vector<fw::AgatGains<double>> gains;       // one per passive joint

  double rate_hz = 1000.0;
  int delay_steps = 0;
  int substeps = 4;
  double duration_s = 0.0;

  double torque_limit_Nm = std::numeric_limits<double>::infinity();
  double dq1_limit_rad_s = std::numeric_limits<double>::infinity();
  SensingSpec sensing;
  bool supervisor = true;
  // The supervisor's thresholds: the defaults of fw::SupervisorConfig, then
  // `supervisor: {...}` overrides. The velocity envelope and the torque limit
  // come from `limits` (see SupervisorConfigOf in sim/sil.hpp).
  fw::SupervisorConfig<double> supervisor_config;
  // Fault injection for the SIL (`faults: {...}`, sim/fault_injection.hpp).
  FaultSpec faults;

  int links_count() const { return static_cast<int>(links.size()); }
  int passive_count() const { return static_cast<int>(passive.size()); }
  long steps() const;  // controller periods in duration_s
};

// Parses and validates; `origin` names the source in messages.
Scenario ParseScenario(const std::string& yaml_text, const std::string& origin);
// Reads `path` and parses it. Throws ScenarioError naming the file.
Scenario LoadScenario(const std::string& path);

// The first comment line of a scenario file, or its description key.
std::string ScenarioSummaryLine(const std::string& path);

}  // namespace sim
