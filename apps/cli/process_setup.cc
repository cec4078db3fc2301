#include "apps/cli/process_setup.h"

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "pipeline/core/error.h"

namespace recon {

// Compiled for the x86-64 baseline itself, so that it runs on the CPU it rejects.
__attribute__((target("arch=x86-64"))) void CheckCpuSupportsBuild() {
#if defined(__x86_64__) && defined(__AVX2__)
  __builtin_cpu_init();
  if (!__builtin_cpu_supports("avx2") || !__builtin_cpu_supports("fma")) {
    std::fputs(
        "error: this rgbd-recon build uses AVX2/FMA instructions (cmake RECON_ARCH=x86-64-v3), which this "
        "CPU lacks; rebuild with cmake -DRECON_ARCH=x86-64\n",
        stderr);
    std::exit(kExitUsage);
  }
#endif
}

// libgomp's idle threads spin before they sleep (OMP_WAIT_POLICY active) and take the cores from
// the threads that work, notably fuse_map's frame decoders (benchmarks/stage_throughput.sh).
// libgomp reads the variable once, in its constructor. An executable's pre-initialiser runs
// before every shared library's constructor, but a setenv there is lost: libc's own initialiser
// resets the environment to the array on the stack. So the pre-initialiser lends that array's
// slot of "_" (the shell's last-command variable, which no library reads) to the variable for
// the libraries' constructors, and main gives the slot back and sets the variable for child
// processes. Without a "_" (or outside an executable) the process re-executes itself with the
// variable set, paying the start-up (loading ~215 libraries) twice.
namespace {

enum class PassiveWait { kNotRun, kUserSet, kLentSlot, kNoSlot };
PassiveWait g_passive_wait = PassiveWait::kNotRun;
char** g_lent_slot = nullptr;
char* g_lent_value = nullptr;
char kPassiveEntry[] = "OMP_WAIT_POLICY=passive";

void LendEnvironmentSlot(int, char**, char** envp) {
  g_passive_wait = PassiveWait::kNoSlot;
  for (char** e = envp; e && *e; ++e)
    if (std::strncmp(*e, "OMP_WAIT_POLICY=", 16) == 0) {
      g_passive_wait = PassiveWait::kUserSet;
      return;
    }
  for (char** e = envp; e && *e; ++e)
    if (std::strncmp(*e, "_=", 2) == 0) {
      g_lent_slot = e, g_lent_value = *e, *e = kPassiveEntry;
      g_passive_wait = PassiveWait::kLentSlot;
      return;
    }
}

using PreInit = void (*)(int, char**, char**);
__attribute__((section(".preinit_array"), used)) const PreInit kLendEnvironmentSlot = &LendEnvironmentSlot;

}  // namespace

void PreferPassiveOpenMpWait(char** argv) {
  if (g_passive_wait == PassiveWait::kLentSlot) {
    *g_lent_slot = g_lent_value;
    ::setenv("OMP_WAIT_POLICY", "passive", 1);
    return;
  }
  if (g_passive_wait == PassiveWait::kUserSet || std::getenv("OMP_WAIT_POLICY") != nullptr) return;
  ::setenv("OMP_WAIT_POLICY", "passive", 1);
  ::execv("/proc/self/exe", argv);  // if it fails the process goes on as it is
}

}  // namespace recon
