// What every executable does first, before it parses its arguments.
#pragma once

namespace recon {

// Exits with a message (code 2) when the CPU lacks the instructions this build was compiled for
// (cmake RECON_ARCH=x86-64-v3: AVX2/FMA) instead of dying with SIGILL later.
void CheckCpuSupportsBuild();
// OMP_WAIT_POLICY=passive for libgomp and child processes unless the user set the variable: set
// before the libraries start (an ELF pre-initialiser), else by re-executing the process.
void PreferPassiveOpenMpWait(char** argv);

}  // namespace recon
