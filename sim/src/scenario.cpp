// Scenario files: strict YAML reading (unknown keys, missing keys, wrong
// types and out-of-range values are errors naming the file and the key).
#include "sim/scenario.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <fstream>
#include <set>
#include <utility>
#include <vector>
#include <sstream>

namespace sim {
namespace {

// A YAML node with its dotted key path, for messages.
class Field {
 public:
  Field(const YAML::Node& node, std::string path, const std::string* origin)
      : node_(node), path_(std::move(path)), origin_(origin) {}

  [[noreturn]] void Fail(const std::string& what) const {
    throw ScenarioError(*origin_ + ": key '" + path_ + "': " + what);
  }

  const std::string& path() const { return path_; }
  const YAML::Node& node() const { return node_; }
  bool IsMap() const { return node_.IsMap(); }
  bool IsScalar() const { return node_.IsScalar(); }

  // Checks that this is a map whose keys are all in `allowed`.
  void ExpectMap(const std::set<std::string>& allowed) const {
    if (!node_.IsMap()) Fail("expected a mapping");
    for (const auto& kv : node_) {
      const std::string key = kv.first.as<std::string>();
      if (allowed.count(key) == 0) {
        std::string list;
        for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
        Child(key).Fail("unknown key (allowed here: " + list + ")");
      }
    }
  }

  Field Child(const std::string& key) const {
    return Field(node_[key], path_.empty() ? key : path_ + "." + key, origin_);
  }
  Field Item(std::size_t i) const {
    return Field(node_[i], path_ + "[" + std::to_string(i) + "]", origin_);
  }
  bool Has(const std::string& key) const { return node_.IsMap() && node_[key].IsDefined(); }

  Field Required(const std::string& key) const {
    if (!Has(key)) Child(key).Fail("missing");
    return Child(key);
  }

  double Number(bool allow_inf = false) const {
    if (!node_.IsScalar()) Fail("expected a number");
    double v = 0.0;
    try {
      v = node_.as<double>();
    } catch (const YAML::Exception&) {
      Fail("expected a number, got '" + node_.Scalar() + "'");
    }
    if (std::isnan(v)) Fail("NaN is not allowed");
    if (std::isinf(v) && !allow_inf) Fail("must be finite (got " + node_.Scalar() + ")");
    return v;
  }
  double Positive(bool allow_inf = false) const {
    const double v = Number(allow_inf);
    if (!(v > 0.0)) Fail("must be > 0 (got " + node_.Scalar() + ")");
    return v;
  }
  double NonNegative() const {
    const double v = Number();
    if (v < 0.0) Fail("must be >= 0 (got " + node_.Scalar() + ")");
    return v;
  }
  long Integer(long lo, long hi) const {
    if (!node_.IsScalar()) Fail("expected an integer");
    long v = 0;
    try {
      v = node_.as<long>();
    } catch (const YAML::Exception&) {
      Fail("expected an integer, got '" + node_.Scalar() + "'");
    }
    if (v < lo || v > hi) {
      Fail("must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "] (got " +
           node_.Scalar() + ")");
    }
    return v;
  }
  bool Bool() const {
    if (!node_.IsScalar()) Fail("expected true or false");
    try {
      return node_.as<bool>();
    } catch (const YAML::Exception&) {
      Fail("expected true or false, got '" + node_.Scalar() + "'");
    }
  }
  std::string String() const {
    if (!node_.IsScalar()) Fail("expected a string");
    return node_.Scalar();
  }
  std::size_t SequenceSize(std::size_t expected_min, std::size_t expected_max) const {
    if (!node_.IsSequence()) Fail("expected a list");
    const std::size_t n = node_.size();
    if (n < expected_min || n > expected_max) {
      Fail("expected " +
           (expected_min == expected_max ? std::to_string(expected_min)
                                         : std::to_string(expected_min) + " to " +
                                               std::to_string(expected_max)) +
           " entries (got " + std::to_string(n) + ")");
    }
    return n;
  }

 private:
  YAML::Node node_;
  std::string path_;
  const std::string* origin_;
};

fw::LinkParams<double> ReadLink(const Field& f, const std::string& suffix, bool pendubot) {
  // Pendubot format: keys m1, l1, lc1, I1, b1, fc1 in the plant map;
  // n-link format: keys m, l, lc, I, b, fc in one list entry.
  auto key = [&](const char* base) { return pendubot ? std::string(base) + suffix : std::string(base); };
  fw::LinkParams<double> link;
  link.m_kg = f.Required(key("m")).Positive();
  link.l_m = f.Required(key("l")).Positive();
  link.lc_m = f.Has(key("lc")) ? f.Child(key("lc")).Positive() : link.l_m / 2.0;
  if (link.lc_m > link.l_m) f.Child(key("lc")).Fail("must be <= " + key("l") + " (the centre of mass lies on the link)");
  link.I_kgm2 = f.Has(key("I")) ? f.Child(key("I")).Positive() : link.m_kg * link.l_m * link.l_m / 3.0;
  if (link.I_kgm2 < link.m_kg * link.lc_m * link.lc_m) {
    (f.Has(key("I")) ? f.Child(key("I")) : f.Child(key("lc")))
        .Fail("inertia about the hinge must be >= m lc^2");
  }
  link.b_Nms = f.Has(key("b")) ? f.Child(key("b")).NonNegative() : 0.0;
  link.fc_Nm = f.Has(key("fc")) ? f.Child(key("fc")).NonNegative() : 0.0;
  return link;
}

fw::Reference<double> ReadReference(const Field& f) {
  if (!f.IsMap()) f.Fail("expected a mapping with a 'kind'");
  const std::string kind = f.Required("kind").String();
  if (kind == "constant") {
    f.ExpectMap({"kind", "value"});
    return fw::Reference<double>::Constant(f.Required("value").Number());
  }
  if (kind == "rotation") {
    f.ExpectMap({"kind", "phase", "rate"});
    return fw::Reference<double>::Rotation(f.Required("phase").Number(), f.Required("rate").Number());
  }
  if (kind == "sine") {
    f.ExpectMap({"kind", "offset", "amplitude", "frequency_hz"});
    return fw::Reference<double>::Sine(f.Required("offset").Number(), f.Required("amplitude").Number(),
                                       f.Required("frequency_hz").NonNegative());
  }
  f.Child("kind").Fail("must be constant, rotation or sine (got '" + kind + "')");
}

fw::AgatGains<double> ReadGains(const Field& f) {
  f.ExpectMap({"Kp", "Fd", "P"});
  fw::AgatGains<double> g;
  g.Kp = f.Required("Kp").Number();
  if (!(g.Kp > 0.0)) f.Child("Kp").Fail("must be > 0 (got " + f.Child("Kp").node().Scalar() + ")");
  const Field fd = f.Required("Fd");
  fd.SequenceSize(2, 2);
  g.Fd1 = fd.Item(0).Number();
  g.Fd2 = fd.Item(1).Number();
  if (!(g.Damping() < 0.0)) {
    fd.Fail("fd = tr(Fd)/2 must be < 0 so that Fd dissipates (got " + std::to_string(g.Damping()) + ")");
  }
  const Field p = f.Required("P");
  p.SequenceSize(2, 2);
  g.c1 = p.Item(0).Number();
  g.c2 = p.Item(1).Number();
  if (!(g.PotentialWeight() > 0.0)) {
    p.Fail("c1 + c2 must be > 0 (got " + std::to_string(g.PotentialWeight()) + ")");
  }
  return g;
}

}  // namespace

long Scenario::steps() const {
  return static_cast<long>(std::floor(duration_s * rate_hz + 1e-9));
}

Scenario ParseScenario(const std::string& yaml_text, const std::string& origin) {
  YAML::Node root;
  try {
    root = YAML::Load(yaml_text);
  } catch (const YAML::Exception& e) {
    throw ScenarioError(origin + ": not valid YAML: " + e.what());
  }
  const Field top(root, "", &origin);
  if (!root.IsMap()) throw ScenarioError(origin + ": expected a YAML mapping at the top level");
  top.ExpectMap({"name", "description", "plant", "initial", "reference", "gains", "loop",
                 "duration_s", "limits", "sensing", "supervisor", "faults"});
  Scenario s;
  s.name = top.Required("name").String();
  if (s.name.empty()) top.Child("name").Fail("must not be empty");
  if (top.Has("description")) s.description = top.Child("description").String();

  // Plant.
  const Field plant = top.Required("plant");
  if (!plant.IsMap()) plant.Fail("expected a mapping");
  s.pendubot_format = !plant.Has("links");
  if (s.pendubot_format) {
    plant.ExpectMap({"m1", "m2", "l1", "l2", "lc1", "lc2", "I1", "I2", "b1", "b2", "fc1", "fc2", "g",
                     "coulomb_width_rad_s"});
    s.links.push_back(ReadLink(plant, "1", true));
    s.links.push_back(ReadLink(plant, "2", true));
    s.passive = {1};
  } else {
    plant.ExpectMap({"links", "passive", "g", "coulomb_width_rad_s"});
    const Field links = plant.Required("links");
    const std::size_t n = links.SequenceSize(2, 6);
    for (std::size_t i = 0; i < n; ++i) {
      const Field l = links.Item(i);
      l.ExpectMap({"m", "l", "lc", "I", "b", "fc"});
      s.links.push_back(ReadLink(l, "", false));
    }
    const Field passive = plant.Required("passive");
    const std::size_t np = passive.SequenceSize(1, n - 1);
    if (np > n - np) {
      passive.Fail("Theorem 2 needs at least as many actuated as passive joints (" + std::to_string(n - np) +
                   " actuated, " + std::to_string(np) + " passive)");
    }
    std::set<long> seen;
    for (std::size_t i = 0; i < np; ++i) {
      const long j = passive.Item(i).Integer(1, static_cast<long>(n));  // one-based in the file
      if (!seen.insert(j).second) passive.Item(i).Fail("joint " + std::to_string(j) + " listed twice");
      s.passive.push_back(static_cast<int>(j - 1));
    }
  }
  if (plant.Has("g")) {
    s.g_m_s2 = plant.Child("g").Number();
    if (s.g_m_s2 < 0.0) plant.Child("g").Fail("must be >= 0");
  }
  if (plant.Has("coulomb_width_rad_s")) s.coulomb_width_rad_s = plant.Child("coulomb_width_rad_s").Positive();
  const int n = s.links_count();
  const int np = s.passive_count();

  // Initial state.
  const Field init = top.Required("initial");
  if (s.pendubot_format) {
    init.ExpectMap({"q1", "dq1", "q2", "dq2"});
    s.q0_rad = {init.Required("q1").Number(), init.Required("q2").Number()};
    s.dq0_rad_s = {init.Required("dq1").Number(), init.Required("dq2").Number()};
  } else {
    init.ExpectMap({"q", "dq"});
    const Field q = init.Required("q");
    const Field dq = init.Required("dq");
    q.SequenceSize(static_cast<std::size_t>(n), static_cast<std::size_t>(n));
    dq.SequenceSize(static_cast<std::size_t>(n), static_cast<std::size_t>(n));
    for (int i = 0; i < n; ++i) {
      s.q0_rad.push_back(q.Item(static_cast<std::size_t>(i)).Number());
      s.dq0_rad_s.push_back(dq.Item(static_cast<std::size_t>(i)).Number());
    }
  }

  // Reference and gains: one mapping (pendubot) or one list entry per passive joint.
  const Field ref = top.Required("reference");
  const Field gains = top.Required("gains");
  if (s.pendubot_format) {
    s.references.push_back(ReadReference(ref));
    s.gains.push_back(ReadGains(gains));
  } else {
    ref.SequenceSize(static_cast<std::size_t>(np), static_cast<std::size_t>(np));
    gains.SequenceSize(static_cast<std::size_t>(np), static_cast<std::size_t>(np));
    for (int j = 0; j < np; ++j) {
      s.references.push_back(ReadReference(ref.Item(static_cast<std::size_t>(j))));
      s.gains.push_back(ReadGains(gains.Item(static_cast<std::size_t>(j))));
    }
  }

  if (top.Has("loop")) {
    const Field loop = top.Child("loop");
    loop.ExpectMap({"rate_hz", "delay_steps", "substeps"});
    if (loop.Has("rate_hz")) {
      s.rate_hz = loop.Child("rate_hz").Positive();
      if (s.rate_hz > 1e6) loop.Child("rate_hz").Fail("must be <= 1e6");
    }
    if (loop.Has("delay_steps")) s.delay_steps = static_cast<int>(loop.Child("delay_steps").Integer(0, 1000));
    if (loop.Has("substeps")) s.substeps = static_cast<int>(loop.Child("substeps").Integer(1, 1000));
  }
  s.duration_s = top.Required("duration_s").Positive();
  if (s.duration_s * s.rate_hz > 1e8) top.Child("duration_s").Fail("more than 1e8 controller periods");

  if (top.Has("limits")) {
    const Field limits = top.Child("limits");
    limits.ExpectMap({"torque_Nm", "dq1_rad_s"});
    if (limits.Has("torque_Nm")) s.torque_limit_Nm = limits.Child("torque_Nm").Positive(true);
    if (limits.Has("dq1_rad_s")) s.dq1_limit_rad_s = limits.Child("dq1_rad_s").Positive(true);
  }
  if (top.Has("sensing")) {
    const Field sensing = top.Child("sensing");
    std::string kind;
    if (sensing.IsScalar()) {
      kind = sensing.String();
    } else {
      sensing.ExpectMap({"kind", "noise_q_rad", "noise_dq_rad_s", "seed"});
      kind = sensing.Required("kind").String();
      if (sensing.Has("noise_q_rad")) s.sensing.noise_q_rad = sensing.Child("noise_q_rad").NonNegative();
      if (sensing.Has("noise_dq_rad_s")) s.sensing.noise_dq_rad_s = sensing.Child("noise_dq_rad_s").NonNegative();
      if (sensing.Has("seed")) s.sensing.seed = static_cast<std::uint64_t>(sensing.Child("seed").Integer(0, 1L << 62));
    }
    if (kind == "ideal") {
      s.sensing.kind = SensingKind::kIdeal;
      if (s.sensing.noise_q_rad > 0.0 || s.sensing.noise_dq_rad_s > 0.0) {
        sensing.Fail("noise needs kind: drive");
      }
    } else if (kind == "drive") {
      s.sensing.kind = SensingKind::kDrive;
    } else {
      (sensing.IsScalar() ? sensing : sensing.Child("kind")).Fail("must be ideal or drive (got '" + kind + "')");
    }
  }
  if (top.Has("supervisor")) {
    const Field sup = top.Child("supervisor");
    if (sup.IsScalar()) {
      s.supervisor = sup.Bool();
    } else {
      // supervisor: {enabled: true, <threshold>: value, ...} (docs/safety.md)
      auto& c = s.supervisor_config;
      const std::vector<std::pair<const char*, std::uint32_t*>> counts{
          {"arm_timeout_periods", &c.arm_timeout_periods},
          {"feedback_timeout_periods", &c.feedback_timeout_periods},
          {"stale_periods", &c.stale_periods},
          {"jump_fault_count", &c.jump_fault_count},
          {"torque_fault_periods", &c.torque_fault_periods},
          {"coupling_fault_periods", &c.coupling_fault_periods},
          {"overrun_fault_periods", &c.overrun_fault_periods},
          {"bus_error_fault_periods", &c.bus_error_fault_periods},
          {"tx_full_fault_periods", &c.tx_full_fault_periods},
          {"safestop_timeout_periods", &c.safestop_timeout_periods}};
      const std::vector<std::pair<const char*, double*>> values{
          {"stale_min_torque_Nm", &c.stale_min_torque_Nm},
          {"jump_margin", &c.jump_margin},
          {"travel_limit_rad", &c.travel_limit_rad},
          {"coupling_warn_ratio", &c.coupling_warn_ratio},
          {"ref_max_speed_rad_s", &c.ref_max_speed_rad_s},
          {"ref_max_accel_rad_s2", &c.ref_max_accel_rad_s2},
          {"safestop_kd_Nms", &c.safestop_kd_Nms},
          {"safestop_max_torque_Nm", &c.safestop_max_torque_Nm},
          {"safestop_done_speed_rad_s", &c.safestop_done_speed_rad_s}};
      std::set<std::string> allowed{"enabled"};
      for (const auto& kv : counts) allowed.insert(kv.first);
      for (const auto& kv : values) allowed.insert(kv.first);
      sup.ExpectMap(allowed);
      if (sup.Has("enabled")) s.supervisor = sup.Child("enabled").Bool();
      for (const auto& kv : counts) {
        if (sup.Has(kv.first)) *kv.second = static_cast<std::uint32_t>(sup.Child(kv.first).Integer(1, 100000000));
      }
      for (const auto& kv : values) {
        if (!sup.Has(kv.first)) continue;
        const std::string key = kv.first;
        // A travel limit may be .inf (off); the rest are finite.
        *kv.second = key == "travel_limit_rad" ? sup.Child(key).Positive(true) : sup.Child(key).NonNegative();
      }
      if (c.jump_margin < 1.0) sup.Child("jump_margin").Fail("must be >= 1");
    }
  }

  if (top.Has("faults")) {
    const Field faults = top.Child("faults");
    const auto& keys = FaultSpec::Keys();
    faults.ExpectMap(std::set<std::string>(keys.begin(), keys.end()));
    for (const auto& kv : faults.node()) {
      const std::string key = kv.first.as<std::string>();
      const Field v = faults.Child(key);
      if (!v.IsScalar()) v.Fail("expected a number");
      try {
        s.faults.Set(key, v.node().Scalar());
      } catch (const std::invalid_argument& e) {
        v.Fail(e.what());
      }
    }
  }

  // The firmware's own validation, as a last net (should never trigger after the above).
  for (int i = 0; i < n; ++i) {
    const auto& l = s.links[static_cast<std::size_t>(i)];
    const fw::ErrorCode c = fw::ValidateLink(l.m_kg, l.l_m, l.lc_m, l.I_kgm2, l.b_Nms, l.fc_Nm);
    if (c != fw::ErrorCode::kOk) {
      throw ScenarioError(origin + ": key 'plant': link " + std::to_string(i + 1) + ": " + fw::ErrorName(c));
    }
  }
  return s;
}

Scenario LoadScenario(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ScenarioError(path + ": cannot read the file");
  std::stringstream text;
  text << in.rdbuf();
  if (in.bad()) throw ScenarioError(path + ": cannot read the file");
  Scenario s = ParseScenario(text.str(), path);
  s.path = path;
  return s;
}

std::string ScenarioSummaryLine(const std::string& path) {
  try {
    const Scenario s = LoadScenario(path);
    return s.description.empty() ? s.name : s.description;
  } catch (const ScenarioError& e) {
    return std::string("(invalid: ") + e.what() + ")";
  }
}

}  // namespace sim
