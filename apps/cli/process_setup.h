// What every executable does first, before it parses its arguments.
#pragma once

namespace recon {

// Exits with a message (code 2) when the CPU lacks the instructions this build was compiled for
// (cmake RECON_ARCH=x86-64-v3: AVX2/FMA) instead of dying with SIGILL later.
void CheckCpuSupportsBuild();
// Re-executes the process with OMP_WAIT_POLICY=passive unless the user set the variable.
void PreferPassiveOpenMpWait(char** argv);

}  // namespace recon
