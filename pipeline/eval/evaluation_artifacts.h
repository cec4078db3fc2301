// The reference evaluation a stage writes beside its trajectory: metrics.json, metrics.txt
// (trajectory_metrics.h) and trajectory_top.png, ate_error.png (plots.h), with their SHA-256 in
// the stage manifest's outputs. One writer for align_pairs (the odometry) and refine_bundle
// (odometry, pose graph, final).
//
// Reference poses are the session's 10_frames/reference.tum, and only when the frames manifest
// lists it (a file left by an older run is not current). Trajectories: camera-to-world, seconds
// and metres, each in its own world frame (the evaluation aligns them).
#pragma once

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "pipeline/eval/trajectory_metrics.h"
#include "pipeline/io/tum_trajectory.h"

namespace recon {

// The reference poses of a session whose frames stage folder is frames_dir, or nullopt when its
// manifest does not list reference.tum. Throws InputError when the manifest or the listed file
// cannot be read.
std::optional<std::vector<StampedPose>> ReadListedReference(const std::string& frames_dir);

// One trajectory to evaluate: json_key names its object in metrics.json and heading its section
// of metrics.txt when several are written together.
struct NamedTrajectory {
  std::string json_key;
  std::string heading;
  std::vector<StampedPose> poses;
};

struct EvaluationOutcome {
  bool evaluated = false;                         // the files were written
  std::string failure;                            // why not, when a reference exists (InputError reason)
  std::vector<TrajectoryEvaluation> evaluations;  // one per trajectory, same order, when evaluated
};

// Evaluates every trajectory against reference with options. With one trajectory metrics.json is
// its JSON object and metrics.txt its table; with several, metrics.json is an object of them
// keyed by json_key and metrics.txt has one "== heading ==" section each. The plots show the
// last trajectory. Writes the four files into dir (atomically) and their SHA-256 into *outputs.
// No reference: nothing is written and evaluated = false with an empty failure; an evaluation
// that fails (too few associated poses) writes nothing and gives its reason in failure.
EvaluationOutcome WriteEvaluationArtifacts(const std::string& dir,
                                           const std::optional<std::vector<StampedPose>>& reference,
                                           const std::vector<NamedTrajectory>& trajectories,
                                           const TrajectoryMetricsOptions& options,
                                           std::map<std::string, std::string>* outputs);

}  // namespace recon
