#include "apps/cli/process_setup.h"

#include <unistd.h>

#include <cstdio>
#include <cstdlib>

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
// libgomp reads the variable once, when it loads, so a process started without it re-executes
// itself with it set (if the re-execution fails the process goes on as it is).
void PreferPassiveOpenMpWait(char** argv) {
  if (std::getenv("OMP_WAIT_POLICY") != nullptr) return;
  ::setenv("OMP_WAIT_POLICY", "passive", 1);
  ::execv("/proc/self/exe", argv);
}

}  // namespace recon
