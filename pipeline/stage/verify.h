// Artifacts verified, not trusted: a stage folder's files are checked against the SHA-256 its
// manifest recorded. RunStage checks the folders of the stages it reads before executing; on a
// mismatch it removes that stage's manifest (so the next plain `recon run` recomputes it instead
// of failing on it forever) and fails naming the file. `recon verify JOB.yaml` checks every folder.
// Within one process a file is hashed once: later checks trust it while its size, mtime (ns) and
// inode are those it had when its hash matched (a rewrite changes them; a new process hashes again).
#pragma once

#include <string>
#include <vector>

namespace recon {

struct OutputProblem {
  std::string path;    // the file (or the manifest itself)
  std::string reason;  // "missing", "content differs from the manifest", ...
};

// The files of <dir>/manifest.yaml's outputs that are missing or differ (an unreadable or
// inconsistent manifest is one problem naming it). Empty when all match.
std::vector<OutputProblem> VerifyStageOutputs(const std::string& dir);

// VerifyStageOutputs on the folder of an upstream stage (named stage_name) before a stage reads
// it; on a problem removes the folder's manifest and throws InputError naming the file and saying
// that the next run recomputes stage_name.
void RequireUpstreamIntact(const std::string& dir, const std::string& stage_name);

}  // namespace recon
