#include "pipeline/eval/evaluation_artifacts.h"

#include "pipeline/core/error.h"
#include "pipeline/eval/plots.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/manifest.h"

namespace recon {

std::optional<std::vector<StampedPose>> ReadListedReference(const std::string& frames_dir) {
  if (!ReadManifest(frames_dir).outputs.count("reference.tum")) return std::nullopt;
  return ReadTumTrajectory(JoinPath(frames_dir, "reference.tum"));
}

EvaluationOutcome WriteEvaluationArtifacts(const std::string& dir,
                                           const std::optional<std::vector<StampedPose>>& reference,
                                           const std::vector<NamedTrajectory>& trajectories,
                                           const TrajectoryMetricsOptions& options,
                                           std::map<std::string, std::string>* outputs) {
  EvaluationOutcome out;
  if (!reference || trajectories.empty()) return out;
  try {
    for (const NamedTrajectory& t : trajectories)
      out.evaluations.push_back(EvaluateTrajectory(t.poses, *reference, options));
  } catch (const InputError& e) {
    out.evaluations.clear();
    out.failure = e.reason();
    return out;
  }
  std::string json, text;
  if (trajectories.size() == 1) {
    json = TrajectoryEvaluationToJson(out.evaluations[0]) + "\n";
    text = TrajectoryEvaluationToText(out.evaluations[0]);
  } else {
    for (size_t k = 0; k < trajectories.size(); ++k) {
      json += (k == 0 ? "{\"" : ",\n \"") + trajectories[k].json_key +
              "\": " + TrajectoryEvaluationToJson(out.evaluations[k]);
      text += (k == 0 ? "== " : "\n== ") + trajectories[k].heading + " ==\n" +
              TrajectoryEvaluationToText(out.evaluations[k]);
    }
    json += "}\n";
  }
  auto put = [&](const std::string& name, const std::string& content) {
    WriteFileAtomic(JoinPath(dir, name), content);
    (*outputs)[name] = Sha256Hex(content);
  };
  put("metrics.json", json);
  put("metrics.txt", text);
  const std::string top = JoinPath(dir, "trajectory_top.png"), err = JoinPath(dir, "ate_error.png");
  WriteAtePlots(out.evaluations.back().ate, top, err);
  (*outputs)["trajectory_top.png"] = Sha256File(top);
  (*outputs)["ate_error.png"] = Sha256File(err);
  out.evaluated = true;
  return out;
}

}  // namespace recon
