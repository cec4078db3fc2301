#include "pipeline/stage/verify.h"

#include <cstdio>

#include "pipeline/core/error.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/manifest.h"

namespace recon {

std::vector<OutputProblem> VerifyStageOutputs(const std::string& dir) {
  std::vector<OutputProblem> problems;
  Manifest m;
  try {
    m = ReadManifest(dir);
  } catch (const InputError& e) {
    problems.push_back({e.path(), e.reason()});
    return problems;
  }
  std::vector<std::pair<std::string, std::string>> outputs(m.outputs.begin(), m.outputs.end());
  std::vector<std::string> why(outputs.size());
#pragma omp parallel for schedule(dynamic, 1)
  for (int i = 0; i < static_cast<int>(outputs.size()); ++i) {
    const std::string path = JoinPath(dir, outputs[i].first);
    if (!FileExists(path)) {
      why[i] = "missing (listed in the manifest)";
      continue;
    }
    try {
      if (Sha256File(path) != outputs[i].second) why[i] = "content differs from the SHA-256 in the manifest";
    } catch (const InputError& e) {
      why[i] = e.reason();
    }
  }
  for (size_t i = 0; i < outputs.size(); ++i)
    if (!why[i].empty()) problems.push_back({JoinPath(dir, outputs[i].first), why[i]});
  return problems;
}

void RequireUpstreamIntact(const std::string& dir, const std::string& stage_name) {
  const std::vector<OutputProblem> problems = VerifyStageOutputs(dir);
  if (problems.empty()) return;
  std::remove(JoinPath(dir, kManifestName).c_str());
  std::string more = problems.size() > 1 ? " (and " + std::to_string(problems.size() - 1) + " more files)" : "";
  throw InputError(problems[0].path, problems[0].reason + more + ": changed or damaged after stage '" + stage_name +
                                         "' wrote it; its manifest was removed, so the next `recon run` recomputes it");
}

}  // namespace recon
