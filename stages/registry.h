// The stage registry: the pipeline's stages in order, which of them are built, and the two
// command-line front doors that use it (a stage executable's main, and `recon`).
//
// Pipeline order and folders (DESIGN.md "Workspace"):
//   extract_frames 10_frames | cache_features 20_features | filter_correspondences 30_correspondences
//   align_pairs 40_pairwise | refine_bundle 50_refined | fuse_map 60_map
#pragma once

#include <string>
#include <vector>

#include "pipeline/driver/stage.h"

namespace recon {

struct StageSlot {
  std::string name, folder, binary;
  const StageDef* def = nullptr;  // nullptr: not built yet
};
// All six stages in pipeline order.
const std::vector<StageSlot>& StageSlots();
const StageSlot* FindStageSlot(const std::string& name);
std::vector<std::string> StageNames();

// LoadJob plus binding every built stage's options and every synthetic session's options, so a
// job is checked whole before anything runs. Throws ConfigError.
JobSpec LoadCheckedJob(const std::string& path, const std::vector<std::string>& overrides);
// <workspace>/<session>/job.resolved.yaml: every key with defaults filled in (atomic write).
std::string ResolvedJobYaml(const JobSpec& job, const SessionSpec& session);
void WriteResolvedJob(const JobSpec& job, const SessionSpec& session);
// threads option -> OpenMP thread count (0 = all cores).
int ResolveThreads(int requested);

// main() of the stage executables: --job, --session, --set, --force, --threads, --quiet, --help,
// --version. Exit codes: 0 ok / up to date, 1 stage failed, 2 usage or job error, 3 bad input.
int StageMain(const std::string& stage, int argc, char** argv);
// main() of `recon`: run, status, defaults, stages.
int ReconMain(int argc, char** argv);

// Every key of job/sessions/stages with type, default, unit and meaning, as commented YAML
// (config/defaults.yaml is this text; a test keeps the two equal).
std::string DefaultsYaml();

}  // namespace recon
