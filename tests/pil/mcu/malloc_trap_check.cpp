// agat-malloc-trap: proves that the malloc trap works. Calls malloc once;
// the linker's --wrap sends it to __wrap_malloc, which prints
// "trap: malloc" and exits with ExitStatus::kTrap (2). The PIL test
// (tests/pil, pil_malloc_trap_qemu) expects exactly that; reaching "done"
// would mean the heap is live.
#include <cstdlib>

#include "semihosting.hpp"

int main() {
  mcu::SemihostWrite0("# agat-malloc-trap: calling malloc\n");
  // volatile: the call and its result cannot be optimised away.
  void* volatile block = std::malloc(16);
  if (block != nullptr) mcu::SemihostWrite0("malloc returned memory\n");
  mcu::SemihostWrite0("done\n");
  return 0;
}
