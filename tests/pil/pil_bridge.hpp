// The closed-loop PIL's host side: QEMU's netduinoplus2 running
// agat-fw-stm32-pil (tests/pil/mcu/board_pil.cpp), its USART1 on a Unix
// socket chardev, and on this side the scenario's plant behind emulated
// AK80-6 drives (sim::PlantNode, lockstep) with the scenario's fault
// injection (sim::FaultInjector), exactly as the in-process SIL
// (sim/src/sil.cpp RunInProcTyped) wires them.
//
// The lockstep protocol (SLCAN lines, '\r'-terminated; see
// hal/stm32f4/usart_slcan.hpp for the format's sources):
//   guest, cycle g:  its frames ("tiiil<dd>"), then the Lawicel status
//                    request "F", with its tick (SysTick) stopped until the answer;
//   bridge:          the frames to the drives in order (OnFrame), the
//                    drives' replies through the fault injector, written as
//                    't' lines; on g = start_cycle also the E2E start command
//                    (fw::board::EncodeCommand); then the status reply "F00".
// So the node's cycle g+1 sees the replies to cycle g: the SIL's order. The
// node was started (Start() in BoardApp's drain) at the beginning of cycle
// start_cycle + 1, which is the SIL's cycle 0 (Start() then the first
// Cycle()). Before that the drives get nothing but status frames (ignored)
// and the injector is not stepped, as the SIL's is not before Start().
//
// The node's state in each cycle comes from its status frames (the PIL node
// configuration sends them every period): STATUS_NODE's state, fault code
// and run time (t_ms = k at 1 kHz; 0xFFFFFFFF: no running step).
// Host-only (exceptions, POSIX).
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "sim/plant_node.hpp"
#include "sim/scenario.hpp"
#include "sim/sil_scalar.hpp"

namespace pil {

struct BridgeOptions {
  std::string qemu = "qemu-system-arm";
  std::string elf;
  std::string work_dir;        // the socket, QEMU's log and the plant log go here
  double timeout_s = 120.0;    // wall-clock bound for the whole run
  long cycles = 0;             // node cycles after the start (the SIL's cycle count)
  long start_cycle = 5;        // the guest cycle after which the start command is sent
  int icount_shift = 0;        // QEMU -icount shift (1 ns per instruction at 0)
  std::vector<std::pair<std::string, std::string>> faults;  // on top of the scenario's
  // Perturbations that must make the test fail (tests/pil/CMakeLists.txt
  // runs them with WILL_FAIL): a reply line with one hex digit changed at
  // this node cycle (-1: none); the true plant's link-2 mass scaled.
  long corrupt_hex_at_cycle = -1;
  double plant_m2_factor = 1.0;
  // The instruction count (pil_closed_loop --count-instructions): QEMU runs
  // with one instruction per translation block and an exec log
  // (-singlestep -d exec,nochain) into a FIFO that a thread of the bridge
  // reads; the instructions executed strictly between the guest's marker
  // calls (board_pil.cpp difference 7; the PCs of AgatPilCycleBegin and
  // AgatPilCycleEnd, Thumb bit clear) are counted per guest cycle.
  bool count_instructions = false;
  std::uint32_t marker_begin_pc = 0;
  std::uint32_t marker_end_pc = 0;
  // With count_instructions: if not empty, "<pc hex> <count>" per PC of the
  // counted instructions (all cycles) is written here at the end, for
  // addr2line (which source line the instructions are spent on).
  std::string pc_histogram_path;
};

struct BridgeResult {
  std::vector<sim::NodeCycleView> cycles;      // per node cycle from the start, from the status frames
  std::vector<sim::PlantStepRecord> plant;     // per plant period
  long guest_cycles = 0;
  long slcan_lines_in = 0;
  long slcan_lines_out = 0;
  long status_frames = 0;
  double wall_s = 0.0;
  std::string qemu_log;                        // QEMU's stdout/stderr
  // With count_instructions: per guest cycle (index g, as guest_cycles
  // counts them), the instructions between the markers.
  std::vector<long> cycle_instructions;
  // ... and per function (QEMU's symbol for the PC: self counts).
  std::vector<std::map<std::string, long>> cycle_symbols;
  long exec_log_lines = 0;
};

// Throws std::runtime_error with the reason (QEMU not found, no connection,
// the time bound, a malformed line from the guest).
BridgeResult RunBridge(const sim::Scenario& s, const BridgeOptions& options);

// The bridge's own SLCAN encoder (independent of the port's, so that the
// two meet only on the wire): "tiiil<dd>\r", upper-case hex.
std::string SlcanLine(std::uint32_t id, const std::uint8_t* data, int len);

}  // namespace pil
