// The command-line front doors over the driver (pipeline/driver): a stage executable's main and
// `recon`'s. Exit codes (all executables): 0 ok / up to date, 1 stage failed or a write failed,
// 2 usage or job error, 3 bad or missing input.
#pragma once

#include <string>

#include "pipeline/stage/stage_table.h"

namespace recon {

// main() of the stage executables (build/bin/recon-<stage>, generated from the stage table):
// --job, --session, --set, --force, --threads, --quiet, --help, --version and the stage's aliases.
int StageMain(StageId stage, int argc, char** argv);
// main() of `recon`: run, status, eval, defaults, stages.
int ReconMain(int argc, char** argv);

}  // namespace recon
