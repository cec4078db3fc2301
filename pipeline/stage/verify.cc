#include "pipeline/stage/verify.h"

#include <sys/stat.h>

#include <cstdio>
#include <map>
#include <mutex>

#include "pipeline/core/error.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/manifest.h"

namespace recon {
namespace {

// Files this process already found intact, by path, with what stat said then: every stage of a
// `recon run` checks the folders it reads, and without this the early stages' files would be
// hashed again by each later stage. A rewrite changes the mtime (ns), size or inode, so it is
// hashed again.
struct Verified {
  off_t size;
  int64_t mtime_ns;
  ino_t inode;
  std::string sha256;
};
std::mutex verified_mutex;
std::map<std::string, Verified> verified_files;

bool StatOf(const std::string& path, Verified* v) {
  struct stat st {};
  if (stat(path.c_str(), &st) != 0) return false;
  v->size = st.st_size;
  v->mtime_ns = int64_t(st.st_mtim.tv_sec) * 1000000000 + st.st_mtim.tv_nsec;
  v->inode = st.st_ino;
  return true;
}

bool KnownIntact(const std::string& path, const std::string& sha256, Verified* now) {
  if (!StatOf(path, now)) return false;
  std::lock_guard<std::mutex> lock(verified_mutex);
  const auto it = verified_files.find(path);
  return it != verified_files.end() && it->second.sha256 == sha256 && it->second.size == now->size &&
         it->second.mtime_ns == now->mtime_ns && it->second.inode == now->inode;
}

}  // namespace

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
      Verified now{};
      if (KnownIntact(path, outputs[i].second, &now)) continue;
      const std::string sha = Sha256File(path);
      if (sha != outputs[i].second) {
        why[i] = "content differs from the SHA-256 in the manifest";
      } else if (now.mtime_ns != 0) {
        now.sha256 = sha;
        std::lock_guard<std::mutex> lock(verified_mutex);
        verified_files[path] = now;
      }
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
