// Running an MCU image on QEMU's netduinoplus2 (STM32F405) for the PIL
// checks: semihosting on, its output (QEMU 7.2 writes it to stderr when no
// chardev is given) merged with QEMU's own messages. Host-only.
#pragma once

#include <sys/wait.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <string>

namespace pil {

inline std::string ShellQuote(const std::string& s) {
  std::string q = "'";
  for (char c : s) {
    if (c == '\'') {
      q += "'\\''";
    } else {
      q += c;
    }
  }
  return q + "'";
}

inline bool FileExists(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return f.good();
}

struct Run {
  std::string output;
  int status = -1;      // QEMU's exit status
  double wall_s = 0.0;
  std::string failure;  // why the run itself failed (empty: it ran)
};

// Runs `shell_command` (stdout and stderr merged) and collects its output.
inline Run RunCommand(const std::string& shell_command, const std::string& qemu, int timeout_s) {
  Run run;
  const auto t0 = std::chrono::steady_clock::now();
  FILE* pipe = popen(shell_command.c_str(), "r");
  if (pipe == nullptr) {
    run.failure = std::string("popen failed: ") + std::strerror(errno);
    return run;
  }
  char buf[4096];
  std::size_t n = 0;
  while ((n = std::fread(buf, 1, sizeof buf, pipe)) > 0) run.output.append(buf, n);
  const int wait_status = pclose(pipe);
  run.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (wait_status == -1 || !WIFEXITED(wait_status)) {
    run.failure = "QEMU did not exit normally (killed by a signal?)";
    return run;
  }
  run.status = WEXITSTATUS(wait_status);
  if (run.status == 124 || run.status == 137) {
    run.failure = "QEMU timed out after " + std::to_string(timeout_s) +
                  " s (the image hung, or semihosting is off)";
  } else if (run.status == 126 || run.status == 127) {
    run.failure = "could not run QEMU '" + qemu + "' (not installed? Debian package qemu-system-arm)";
  }
  return run;
}

// The image `elf` under semihosting; `extra_args` go to QEMU as they are
// (already quoted).
inline Run RunQemu(const std::string& qemu, const std::string& elf, int timeout_s, const std::string& extra_args) {
  const std::string cmd = "timeout -k 5 " + std::to_string(timeout_s) + " " + ShellQuote(qemu) +
                          " -M netduinoplus2 -nographic"
                          " -semihosting-config enable=on,target=native " +
                          extra_args + (extra_args.empty() ? "" : " ") + "-kernel " + ShellQuote(elf) +
                          " </dev/null 2>&1";
  std::printf("pil: running %s\n", cmd.c_str());
  std::fflush(stdout);
  return RunCommand(cmd, qemu, timeout_s);
}

}  // namespace pil
