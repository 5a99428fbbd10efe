// agat-watchdog-boot: the MCU's boot order and the supervisor in float on
// the Cortex-M4F, for the PIL check (tests/pil/pil_watchdog_check.cpp).
//
//   1. read and clear the reset cause (RCC_CSR); after a watchdog reset,
//      latch the node's watchdog fault, whose first cycles put the drives in
//      the safe state (zero torque, then exit motor mode);
//   2. start the IWDG, timed for at least kBoardWatchdogMinTimeout_us at the
//      fastest LSI;
//   3. otherwise start the node (arming: enter motor mode);
//   4. run kCycles control cycles, refreshing the IWDG in each.
// This board has no CAN driver yet: the frames a cycle returns are counted,
// not sent, and no reply ever arrives. So the node, started, must end in its
// startup timeout (arm_timeout) through zero torque and exit motor mode.
// The cycles are logical (not paced by a timer): the check is of the order
// of things and of the supervisor's decisions, not of time.
//
// Prints through semihosting (one line each, parsed by the checker):
//   reset_csr <hex> cause <name>
//   iwdg pr <n> rlr <n> min_timeout_us <n> max_timeout_us <n> start <error name>
//   cycle <c> state <name> fault <code> <name> frames <n>   (whenever state or fault changes)
//   frames <total> refreshes <n>
//   done
// Exit status 0 when it ran to the end; 1 when the node or the watchdog
// could not be set up; 2 on a trap.
#include <cstddef>
#include <cstdint>

#include "board_node.hpp"
#include "decimal_format.hpp"
#include "fw/error_code.hpp"
#include "fw/supervisor.hpp"
#include "semihosting.hpp"
#include "stm32f4_watchdog.hpp"

namespace {

using Line = mcu::TextLine<128>;
constexpr std::int32_t kCycles = 600;

mcu::BoardNode<float> g_node;
mcu::BoardNode<float>::Frames g_frames;

void Print(Line& line) {
  line.Append("\n");
  mcu::SemihostWrite0(line.c_str());
}

Line& AppendHex(Line& line, std::uint32_t v) {
  static constexpr char kDigits[] = "0123456789abcdef";
  char text[11] = {'0', 'x'};
  for (int i = 0; i < 8; ++i) text[2 + i] = kDigits[(v >> (28 - 4 * i)) & 0xFu];
  text[10] = '\0';
  return line.Append(text);
}

}  // namespace

int main() {
  mcu::SemihostWrite0("# agat-watchdog-boot: boot order, IWDG and supervisor (float) on Cortex-M4F\n");
  const fw::ErrorCode init = mcu::InitBoardNode(&g_node);
  if (init != fw::ErrorCode::kOk) {
    Line line;
    line.Append("error init ").AppendInt(static_cast<std::int32_t>(init)).Append(" ").Append(fw::ErrorName(init));
    Print(line);
    return 1;
  }
  mcu::stm32f4::MmioBus bus;
  const mcu::stm32f4::ResetCause cause = mcu::stm32f4::BootSafe(bus, &g_node);
  {
    Line line;
    line.Append("reset_csr ");
    AppendHex(line, cause.csr).Append(" cause ").Append(cause.name());
    Print(line);
  }
  mcu::stm32f4::IwdgTiming timing;
  fw::ErrorCode wd = mcu::stm32f4::ComputeIwdgTiming(mcu::kBoardWatchdogMinTimeout_us, &timing);
  if (wd == fw::ErrorCode::kOk) wd = mcu::stm32f4::StartIwdg(bus, timing, 1000u);
  {
    Line line;
    line.Append("iwdg pr ").AppendInt(static_cast<std::int32_t>(timing.prescaler_code));
    line.Append(" rlr ").AppendInt(static_cast<std::int32_t>(timing.reload));
    line.Append(" min_timeout_us ").AppendInt(static_cast<std::int32_t>(timing.min_timeout_us));
    line.Append(" max_timeout_us ").AppendInt(static_cast<std::int32_t>(timing.max_timeout_us));
    line.Append(" start ").Append(fw::ErrorName(wd));
    Print(line);
  }
  if (wd != fw::ErrorCode::kOk) return 1;
  if (!cause.watchdog()) g_node.Start();

  fw::NodeState last_state = fw::NodeState::kDisabled;
  fw::FaultCode last_fault = fw::FaultCode::kNone;
  std::int32_t total_frames = 0;
  std::int32_t refreshes = 0;
  for (std::int32_t c = 0; c < kCycles; ++c) {
    const int n = g_node.Cycle(&g_frames);
    total_frames += n;
    mcu::stm32f4::RefreshIwdg(bus);
    ++refreshes;
    const fw::NodeState state = g_node.state();
    const fw::FaultCode fault = g_node.fault().code;
    if (c == 0 || state != last_state || fault != last_fault || n != 0) {
      // Every cycle that sent frames, or changed state: few, the node idles
      // in arming (no frames) and in fault.
      Line line;
      line.Append("cycle ").AppendInt(c).Append(" state ").Append(fw::NodeStateName(state));
      line.Append(" fault ").AppendInt(static_cast<std::int32_t>(fault)).Append(" ").Append(fw::FaultName(fault));
      line.Append(" frames ").AppendInt(n);
      Print(line);
    }
    last_state = state;
    last_fault = fault;
  }
  Line line;
  line.Append("frames ").AppendInt(total_frames).Append(" refreshes ").AppendInt(refreshes);
  Print(line);
  mcu::SemihostWrite0("done\n");
  return 0;
}
