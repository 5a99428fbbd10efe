// The device layer, the firmware node and the plant node, on the in-process
// bus: arming and disarming, timeouts, frames that must be ignored, the
// emulated AK80-6's behaviour, and the in-process SIL against the joined
// logs of the same run.
#include <catch2/catch.hpp>

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "fw/firmware_node.hpp"
#include "fw/mit_protocol.hpp"
#include "inproc_bus.hpp"
#include "sim/control_setup.hpp"
#include "sim/plant_node.hpp"
#include "sim/scenario.hpp"
#include "sim/sil.hpp"

namespace fs = std::filesystem;
using Node = fw::FirmwareNode<double, 2, 1>;

namespace {

const char* kStabilise = R"(
name: sil-test
plant: {m1: 0.25, m2: 0.2, l1: 0.5, l2: 0.5}
initial: {q1: 0.0, dq1: -1.0, q2: -1.5707963267948966, dq2: 2.0}
reference: {kind: constant, value: 0.0}
gains: {Kp: 3.0, Fd: [-1.5, -2.0], P: [2.0, 1.5]}
loop: {rate_hz: 1000, delay_steps: 0, substeps: 4}
duration_s: 5.0
limits: {torque_Nm: 12.0, dq1_rad_s: 22.5}
sensing: drive
supervisor: true
)";

sim::Scenario Stabilise(double duration_s = 5.0) {
  sim::Scenario s = sim::ParseScenario(kStabilise, "test");
  s.duration_s = duration_s;
  return s;
}

std::unique_ptr<Node> MakeNode(const sim::Scenario& s) {
  fw::ControlStep<double, 2, 1> control;
  REQUIRE(sim::InitControlStep<2, 1>(s, &control) == fw::ErrorCode::kOk);
  auto node = std::make_unique<Node>();
  REQUIRE(node->Init(control, fw::MitDriveConfig<double, 2>{}, sim::NodeTimingOf(s), sim::SupervisorConfigOf(s),
                     s.supervisor) == fw::ErrorCode::kOk);
  return node;
}

bool IsSpecial(const fw::CanFrame& f, fw::mit::Special what) {
  fw::mit::Special w{};
  return fw::mit::DecodeSpecial(f, &w) == fw::mit::DecodeStatus::kOk && w == what;
}

double TorqueOf(const fw::CanFrame& f) {
  fw::mit::Command<double> c;
  REQUIRE(fw::mit::DecodeCommand(f, static_cast<std::uint8_t>(f.id), fw::DriveProfile<double>::Ak80_6(), &c) ==
          fw::mit::DecodeStatus::kOk);
  return c.t_ff_Nm;
}

// A reply from motor `id` with the given state.
fw::CanFrame ReplyFrom(std::uint8_t id, double p, double v) {
  return fw::mit::EncodeReply(0, id, p, v, 0.0, fw::DriveProfile<double>::Ak80_6());
}

class StringSink : public sim::RowSink {
 public:
  void Header(const std::vector<std::string>& c) override {
    for (const auto& s : c) text += s + ",";
    text += "\n";
  }
  void Row(const double* v, int n, const char* state) override {
    for (int i = 0; i < n; ++i) sim::AppendNumber(&text, v[i]), text += ',';
    text += state;
    text += '\n';
  }
  std::string text;
};

}  // namespace

TEST_CASE("arming: enter motor mode on every drive, then run when both replied", "[sil][node]") {
  auto node = MakeNode(Stabilise());
  Node::Frames out{};
  CHECK(node->Cycle(&out) == 0);  // disabled: nothing is sent
  node->Start();
  REQUIRE(node->Cycle(&out) == 2);
  CHECK(IsSpecial(out[0], fw::mit::Special::kEnterMotorMode));
  CHECK(out[0].id == 1);
  CHECK(out[1].id == 2);
  CHECK(node->state() == fw::NodeState::kArming);
  node->Receive(ReplyFrom(1, 0.0, 0.0));
  CHECK(node->Cycle(&out) == 0);  // only one drive replied: still arming
  node->Receive(ReplyFrom(2, -0.5, 0.0));
  REQUIRE(node->Cycle(&out) == 2);  // the first running cycle, in the same period
  CHECK(node->state() == fw::NodeState::kRunning);
  CHECK(node->record().k == 0);
  CHECK(node->record().q_rad(1) == Approx(-0.5).margin(4e-4));
  CHECK(std::fabs(TorqueOf(out[0])) > 0.01);     // the shoulder gets the law's torque
  CHECK(std::fabs(TorqueOf(out[1])) < 0.003);    // the elbow: zero (12-bit code 2047 = -2.9 mN m)
}

TEST_CASE("arming times out when a drive never replies, then disarms", "[sil][node]") {
  const sim::Scenario s = Stabilise();
  auto node = MakeNode(s);
  const auto timeout = sim::SupervisorConfigOf(s).arm_timeout_periods;
  node->Start();
  Node::Frames out{};
  REQUIRE(node->Cycle(&out) == 2);
  std::uint32_t cycles = 1;
  int n = 0;
  while ((n = node->Cycle(&out)) == 0) {
    node->Receive(ReplyFrom(1, 0.0, 0.0));  // motor 2 is silent
    ++cycles;
    REQUIRE(cycles < 10 * timeout);
  }
  // cycles = the enter cycle plus the silent ones: the fault comes in the
  // timeout-th period after the enter frames.
  CHECK(cycles == timeout);
  CHECK(node->fault().code == fw::FaultCode::kArmTimeout);
  CHECK(node->fault().joint == 1);  // motor 2, the silent one
  CHECK(n == 2);
  CHECK(TorqueOf(out[0]) == Approx(0.0).margin(0.003));  // zero torque first
  REQUIRE(node->Cycle(&out) == 2);
  CHECK(IsSpecial(out[0], fw::mit::Special::kExitMotorMode));
  CHECK(IsSpecial(out[1], fw::mit::Special::kExitMotorMode));
  CHECK(node->state() == fw::NodeState::kFault);
  CHECK(node->Cycle(&out) == 0);  // latched: nothing more is sent
  node->Start();
  CHECK(node->state() == fw::NodeState::kFault);  // no restart from a fault
  CHECK(node->Clear());
  CHECK(node->state() == fw::NodeState::kDisabled);  // clear returns to disabled, never to running
}

TEST_CASE("arming refuses a reply at an encoding limit", "[sil][node]") {
  auto node = MakeNode(Stabilise());
  node->Start();
  Node::Frames out{};
  node->Cycle(&out);
  node->Receive(ReplyFrom(1, 0.0, 30.0));  // beyond +22.5 rad/s: the velocity code saturates
  node->Receive(ReplyFrom(2, 0.0, 0.0));
  REQUIRE(node->Cycle(&out) == 2);
  CHECK(node->fault().code == fw::FaultCode::kArmStateInvalid);
  CHECK(node->state() == fw::NodeState::kSafeStop);
}

TEST_CASE("frames that are not our drives' replies are counted and never used", "[sil][node]") {
  const sim::Scenario s = Stabilise();
  auto node = MakeNode(s);
  node->Start();
  Node::Frames out{};
  node->Cycle(&out);
  node->Receive(ReplyFrom(1, 0.0, 0.0));
  node->Receive(ReplyFrom(2, 0.0, 0.0));
  REQUIRE(node->Cycle(&out) == 2);
  REQUIRE(node->state() == fw::NodeState::kRunning);
  fw::CanFrame foreign = ReplyFrom(1, 1.0, 0.0);
  foreign.id = 0x123;
  fw::CanFrame wrong_length = ReplyFrom(1, 1.0, 0.0);
  wrong_length.len = 8;
  const fw::CanFrame unknown_motor = ReplyFrom(9, 1.0, 0.0);
  // Only junk from now on: the feedback timeout must still fire, on time.
  int cycles = 0;
  while (node->state() == fw::NodeState::kRunning) {
    CHECK(node->Receive(foreign) == fw::RxKind::kForeignId);
    CHECK(node->Receive(wrong_length) == fw::RxKind::kWrongLength);
    CHECK(node->Receive(unknown_motor) == fw::RxKind::kUnknownMotor);
    node->Cycle(&out);
    ++cycles;
    REQUIRE(cycles < 1000);
  }
  CHECK(cycles == static_cast<int>(sim::SupervisorConfigOf(s).feedback_timeout_periods));
  CHECK(node->fault().code == fw::FaultCode::kFeedbackTimeout);
  const auto& c = node->drives().counters();
  CHECK(c.feedback == 2);
  CHECK(c.foreign_id == static_cast<std::uint32_t>(cycles));
  CHECK(c.wrong_length == static_cast<std::uint32_t>(cycles));
  CHECK(c.unknown_motor == static_cast<std::uint32_t>(cycles));
  CHECK(node->drives().feedback(0).position_rad == Approx(0.0).margin(4e-4));  // never moved to 1.0
}

TEST_CASE("a stop request at rest: zero torque, exit motor mode, disabled", "[sil][node]") {
  auto node = MakeNode(Stabilise());
  node->Start();
  Node::Frames out{};
  node->Cycle(&out);
  node->Receive(ReplyFrom(1, 0.0, 0.0));
  node->Receive(ReplyFrom(2, 0.0, 0.0));
  node->Cycle(&out);
  node->RequestStop();
  REQUIRE(node->Cycle(&out) == 2);
  CHECK(TorqueOf(out[0]) == Approx(0.0).margin(0.003));
  REQUIRE(node->Cycle(&out) == 2);
  CHECK(IsSpecial(out[0], fw::mit::Special::kExitMotorMode));
  CHECK(node->state() == fw::NodeState::kDisabled);
  CHECK(node->Finished());
  CHECK(node->fault().code == fw::FaultCode::kNone);
}

TEST_CASE("the emulated AK80-6: modes, replies, set zero, its own timeout", "[sil][plant]") {
  const sim::Scenario s = Stabilise();
  sim::PlantNodeOptions o;
  o.lockstep = false;
  o.drive_timeout_s = 0.05;
  auto plant = sim::PlantNode::Create(s, o);
  std::vector<sim::PlantEvent> events;
  std::vector<sim::PlantStepRecord> steps;
  plant->on_event = [&](const sim::PlantEvent& e) { events.push_back(e); };
  plant->on_step = [&](const sim::PlantStepRecord& r) { steps.push_back(r); };
  const auto profile = fw::DriveProfile<double>::Ak80_6();
  std::vector<fw::CanFrame> replies;

  // A command outside motor mode: ignored, no reply, no torque.
  plant->OnFrame(fw::mit::EncodeCommand(1, fw::mit::TorqueCommand(5.0), profile), 0.0, &replies);
  CHECK(replies.empty());
  plant->AdvancePeriod(0.0);
  CHECK(steps.back().tau_Nm[0] == 0.0);

  // Enter motor mode: the reply carries the state (motor id first).
  plant->OnFrame(fw::mit::EncodeSpecial(1, fw::mit::Special::kEnterMotorMode), 0.001, &replies);
  REQUIRE(replies.size() == 1);
  fw::mit::Reply<double> r;
  REQUIRE(fw::mit::DecodeReply(replies[0], 0, profile, &r) == fw::mit::DecodeStatus::kOk);
  CHECK(r.motor_id == 1);
  CHECK(r.p_rad == Approx(steps.back().q_rad[0] + 0.001 * 0).margin(0.05));
  CHECK(r.v_rad_s == Approx(-1.0).margin(0.2));

  // A command in motor mode: applied and answered.
  replies.clear();
  plant->OnFrame(fw::mit::EncodeCommand(1, fw::mit::TorqueCommand(5.0), profile), 0.002, &replies);
  CHECK(replies.size() == 1);
  plant->AdvancePeriod(0.003);
  CHECK(steps.back().tau_Nm[0] == Approx(5.0).margin(0.006));
  // The drive's timeout: still applied at 50 ms, zero after.
  plant->AdvancePeriod(0.051);
  CHECK(steps.back().tau_Nm[0] == Approx(5.0).margin(0.006));
  plant->AdvancePeriod(0.0525);
  CHECK(steps.back().tau_Nm[0] == 0.0);
  CHECK(steps.back().timed_out_mask == 1U);
  REQUIRE(!events.empty());
  CHECK(events.back().text.find("command timeout") != std::string::npos);

  // Set zero: the position reads zero afterwards.
  replies.clear();
  plant->OnFrame(fw::mit::EncodeSpecial(2, fw::mit::Special::kSetZero), 0.06, &replies);
  REQUIRE(replies.size() == 1);
  REQUIRE(fw::mit::DecodeReply(replies[0], 0, profile, &r) == fw::mit::DecodeStatus::kOk);
  CHECK(r.motor_id == 2);
  CHECK(r.p_rad == Approx(0.0).margin(4e-4));

  // Exit motor mode: torque zero even with a fresh command before it.
  replies.clear();
  plant->OnFrame(fw::mit::EncodeCommand(1, fw::mit::TorqueCommand(3.0), profile), 0.07, &replies);
  plant->OnFrame(fw::mit::EncodeSpecial(1, fw::mit::Special::kExitMotorMode), 0.07, &replies);
  plant->AdvancePeriod(0.071);
  CHECK(steps.back().tau_Nm[0] == 0.0);
  CHECK((steps.back().motor_mode_mask & 1U) == 0U);

  // Other lengths and IDs are ignored.
  replies.clear();
  fw::CanFrame odd = fw::mit::EncodeSpecial(1, fw::mit::Special::kEnterMotorMode);
  odd.len = 7;
  plant->OnFrame(odd, 0.08, &replies);
  odd.len = 8;
  odd.id = 0x55;
  plant->OnFrame(odd, 0.08, &replies);
  CHECK(replies.empty());
}

TEST_CASE("lockstep: the plant steps once every drive has a command", "[sil][plant]") {
  auto plant = sim::PlantNode::Create(Stabilise(), sim::PlantNodeOptions{});
  const auto profile = fw::DriveProfile<double>::Ak80_6();
  std::vector<fw::CanFrame> replies;
  for (std::uint8_t id : {1, 2}) plant->OnFrame(fw::mit::EncodeSpecial(id, fw::mit::Special::kEnterMotorMode), 0, &replies);
  CHECK(replies.size() == 2);
  replies.clear();
  plant->OnFrame(fw::mit::EncodeCommand(1, fw::mit::TorqueCommand(1.0), profile), 0, &replies);
  CHECK(plant->steps() == 0);
  CHECK(replies.empty());
  plant->OnFrame(fw::mit::EncodeCommand(2, fw::mit::TorqueCommand(0.0), profile), 0, &replies);
  CHECK(plant->steps() == 1);
  CHECK(replies.size() == 2);  // both drives answer with the new state
}

TEST_CASE("in-process SIL: converges, bounded by the drive, and the joined logs give the same bytes", "[sil]") {
  const sim::Scenario s = Stabilise(5.0);
  const fs::path dir = fs::temp_directory_path() / ("agat-sil-test-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  sim::InProcOptions o;
  o.plant_log_path = (dir / "plant_log.csv").string();
  o.fw_log_path = (dir / "fw_log.csv").string();
  StringSink direct;
  const sim::RunResult r = sim::RunInProc(s, &direct, o);
  CHECK(r.steps == s.steps());
  CHECK(r.summary.rows() == s.steps() + 1);
  // The AK80-6 quantisation (3.8e-4 rad per position code) bounds the accuracy.
  CHECK(r.summary.final_abs_e_rad() < 5e-3);
  CHECK(r.summary.max_abs_u_Nm() <= 12.0);
  CHECK(r.faults.empty());
  StringSink joined;
  const sim::RunResult j = sim::JoinLogs(s, o.plant_log_path, o.fw_log_path, &joined);
  CHECK(j.steps == r.steps);
  CHECK(joined.text == direct.text);
  // A truncated firmware log is an error that names the file.
  {
    std::FILE* f = std::fopen(o.fw_log_path.c_str(), "r+");
    REQUIRE(f != nullptr);
    std::fclose(f);
    fs::resize_file(o.fw_log_path, fs::file_size(o.fw_log_path) / 2);
  }
  StringSink broken;
  CHECK_THROWS_WITH(sim::JoinLogs(s, o.plant_log_path, o.fw_log_path, &broken),
                    Catch::Contains("fw_log.csv"));
  fs::remove_all(dir);
}
