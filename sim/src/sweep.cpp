#include "sim/sweep.hpp"

#include <atomic>
#include <chrono>
#include <cmath>
#include <stdexcept>
#include <mutex>
#include <optional>
#include <thread>

#include "sim/outputs.hpp"

namespace sim {

GridAxis ParseGridAxis(const std::string& spec) {
  const auto eq = spec.find('=');
  const auto c1 = spec.find(':', eq == std::string::npos ? 0 : eq);
  const auto c2 = c1 == std::string::npos ? std::string::npos : spec.find(':', c1 + 1);
  if (eq == std::string::npos || c1 == std::string::npos || c2 == std::string::npos || eq == 0) {
    throw std::invalid_argument("grid '" + spec + "': expected NAME=LO:HI:N, e.g. q2=-3.1416:3.1416:41");
  }
  GridAxis a;
  a.quantity = spec.substr(0, eq);
  try {
    std::size_t used = 0;
    const std::string lo = spec.substr(eq + 1, c1 - eq - 1);
    const std::string hi = spec.substr(c1 + 1, c2 - c1 - 1);
    const std::string n = spec.substr(c2 + 1);
    a.lo = std::stod(lo, &used);
    if (used != lo.size()) throw std::invalid_argument(lo);
    a.hi = std::stod(hi, &used);
    if (used != hi.size()) throw std::invalid_argument(hi);
    a.n = std::stoi(n, &used);
    if (used != n.size()) throw std::invalid_argument(n);
  } catch (const std::exception&) {
    throw std::invalid_argument("grid '" + spec + "': LO and HI must be numbers and N an integer");
  }
  if (!std::isfinite(a.lo) || !std::isfinite(a.hi)) throw std::invalid_argument("grid '" + spec + "': LO and HI must be finite");
  if (a.n < 1 || a.n > 2000) throw std::invalid_argument("grid '" + spec + "': N must be in [1, 2000]");
  Scenario probe;
  // As many joints as a node can have: a joint the scenario lacks is caught
  // when the sweep sets it (SetQuantity throws, naming the joint).
  probe.q0_rad.assign(fw::kMaxJoints, 0.0);
  probe.dq0_rad_s.assign(fw::kMaxJoints, 0.0);
  probe.fw.passive_count = 1;
  probe.fw.references[0] = fw::Reference<double>::Rotation(0.0, 0.0);
  probe.fw.gains[0] = fw::AgatGains<double>{1.0, 1.0, 1.0, -1.0, -1.0};
  SetQuantity(&probe, a.quantity, a.lo);  // throws for an unknown quantity
  return a;
}

void SetQuantity(Scenario* s, const std::string& q, double v) {
  auto joint = [&](int i) -> std::size_t {
    if (i >= static_cast<int>(s->q0_rad.size())) {
      throw std::invalid_argument("sweep quantity '" + q + "': the plant has no joint " + std::to_string(i + 1));
    }
    return static_cast<std::size_t>(i);
  };
  if (q.size() >= 2 && q[0] == 'q' && std::isdigit(static_cast<unsigned char>(q[1])) && q.size() == 2) {
    s->q0_rad[joint(q[1] - '1')] = v;
  } else if (q.size() == 3 && q[0] == 'd' && q[1] == 'q' && std::isdigit(static_cast<unsigned char>(q[2]))) {
    s->dq0_rad_s[joint(q[2] - '1')] = v;
  } else if (q == "rate" || q == "phase") {
    for (int j = 0; j < s->fw.passive_count; ++j) {
      auto& r = s->fw.references[static_cast<std::size_t>(j)];
      if (r.kind != fw::ReferenceKind::kRotation) {
        throw std::invalid_argument("sweep quantity '" + q + "' needs a rotation reference");
      }
      (q == "rate" ? r.rate_rad_s : r.phase_rad) = v;
    }
  } else if (q == "Kp") {
    if (!(v > 0.0)) throw std::invalid_argument("sweep quantity 'Kp' must stay > 0");
    for (int j = 0; j < s->fw.passive_count; ++j) s->fw.gains[static_cast<std::size_t>(j)].Kp = v;
  } else if (!SetReferenceQuantity(s, q, v)) {
    throw std::invalid_argument("unknown sweep quantity '" + q +
                                "' (use q1, dq1, q2, dq2, ..., rate, phase, Kp, ref_value, ref_rate, ref_amplitude, "
                                "ref_frequency)");
  }
}

const char* CellClassName(CellClass c) {
  switch (c) {
    case CellClass::kTracked: return "tracked";
    case CellClass::kNotConverged: return "not_converged";
    case CellClass::kEscaped: return "escaped";
    case CellClass::kTorqueBound: return "torque_bound";
    case CellClass::kFaulted: return "faulted";
  }
  return "unknown";
}

CellClass Classify(const Scenario& s, const RunResult& r) {
  // When did the shoulder escape? The direct loop's overspeed stop (206),
  // or |dq1| over 50 rad/s (the plant usually diverges right after).
  std::optional<double> t_escape = r.summary.t_escape_s();
  std::optional<double> t_fault;  // the first fault other than overspeed
  for (const auto& f : r.faults) {
    if (f.code == static_cast<int>(fw::FaultCode::kOverspeed)) {
      if (!t_escape || f.t_s < *t_escape) t_escape = f.t_s;
    } else if (!t_fault) {
      t_fault = f.t_s;
    }
  }
  const bool over_limit = r.summary.max_abs_dq_act_rad_s() > s.fw.supervisor.dq_envelope_rad_s;
  const bool diverged = r.stop_reason != "duration";
  if (t_escape && (!t_fault || *t_escape <= *t_fault)) return CellClass::kEscaped;
  if (t_fault || diverged) return CellClass::kFaulted;
  if (over_limit) return CellClass::kEscaped;
  if (r.torque_limited_steps > 0) return CellClass::kTorqueBound;
  return r.summary.t_converge_s() ? CellClass::kTracked : CellClass::kNotConverged;
}

std::vector<Cell> Sweep(const Scenario& base, const GridAxis& x, const GridAxis& y, int threads,
                        const std::function<void(long, long)>& progress, const SweepPrediction* predict,
                        const StartShift& shift) {
  const long total = static_cast<long>(x.n) * y.n;
  std::vector<Cell> cells(static_cast<std::size_t>(total));
  std::atomic<long> next{0};
  std::atomic<long> done{0};
  std::atomic<bool> failed{false};
  std::string failure;
  std::mutex failure_mutex;
  auto worker = [&]() {
    for (long i = next++; i < total && !failed; i = next++) {
      Cell& c = cells[static_cast<std::size_t>(i)];
      c.x = x.Value(static_cast<int>(i / y.n));
      c.y = y.Value(static_cast<int>(i % y.n));
      try {
        Scenario s = base;
        SetQuantity(&s, x.quantity, c.x);
        SetQuantity(&s, y.quantity, c.y);
        for (double& q : s.q0_rad) q += shift.q_rad;
        for (double& v : s.dq0_rad_s) v += shift.dq_rad_s;
        c.result = Run(s, nullptr);
        c.cls = Classify(s, c.result);
        if (predict != nullptr) {
          c.prediction = Predict(s, predict->horizon_s, predict->envelope_rad_s, predict->scalar, predict->substeps,
                                 predict->shadow);
          c.predicted = true;
        }
      } catch (const std::exception& e) {
        std::lock_guard<std::mutex> lock(failure_mutex);
        failure = e.what();
        failed = true;
      }
      ++done;
    }
  };
  const int n_threads = std::max(1, threads);
  std::vector<std::thread> pool;
  for (int t = 0; t < n_threads; ++t) pool.emplace_back(worker);
  long reported = -1;
  auto last = std::chrono::steady_clock::now();
  while (done.load() < total && !failed) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    const auto now = std::chrono::steady_clock::now();
    if (progress && now - last > std::chrono::milliseconds(500) && done.load() != reported) {
      reported = done.load();
      progress(reported, total);
      last = now;
    }
  }
  for (auto& t : pool) t.join();
  if (failed) throw std::runtime_error(failure);
  if (progress) progress(total, total);
  return cells;
}

std::string SweepCsv(const std::vector<Cell>& cells) {
  bool predicted = false;
  for (const Cell& c : cells) predicted = predicted || c.predicted;
  std::string out = "x,y,class,final_abs_e,t_converge_s,max_abs_u1_Nm,max_abs_dq1_rad_s,t_escape_s,stop,t_envelope_s";
  out += predicted ? ",predict,predict_t_s,predict_joint,predict_cause,predict_divergence_rad\n" : "\n";
  for (const Cell& c : cells) {
    const SummaryAccumulator& m = c.result.summary;
    AppendNumber(&out, c.x);
    out += ',';
    AppendNumber(&out, c.y);
    out += ',' + std::to_string(static_cast<int>(c.cls)) + ',';
    AppendNumber(&out, m.final_abs_e_rad());
    out += ',';
    if (m.t_converge_s()) AppendNumber(&out, *m.t_converge_s());
    out += ',';
    AppendNumber(&out, m.max_abs_u_Nm());
    out += ',';
    AppendNumber(&out, m.max_abs_dq_act_rad_s());
    out += ',';
    if (m.t_escape_s()) AppendNumber(&out, *m.t_escape_s());
    out += ',';
    out += c.result.faults.empty() ? c.result.stop_reason : c.result.faults.front().name;
    out += ',';
    if (m.t_envelope_s()) AppendNumber(&out, *m.t_envelope_s());
    if (predicted) {
      const PredictionResult& p = c.prediction;
      out += c.predicted ? (p.refused ? ",refuse," : ",accept,") : ",,";
      if (p.refused) AppendNumber(&out, p.t_s);
      out += ',';
      if (p.refused && p.joint >= 0) out += std::to_string(p.joint + 1);
      out += ',';
      if (p.refused) out += fw::ErrorName(p.cause);
      out += ',';
      if (c.predicted) AppendNumber(&out, p.max_divergence_rad);
    }
    out += '\n';
  }
  return out;
}

}  // namespace sim
