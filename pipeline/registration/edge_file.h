// 40_pairwise/edges.bin: the pairwise edges of a session (binary artifact "RCEDGES1", v1).
//
// Per edge: i, j (uint32, i < j), ok (uint8), reason (string: "ok", or why the pair failed, e.g.
// "too_few_inliers", "degenerate"), method (string: "svd", "svd+icp"), j_from_i (tx ty tz qx qy
// qz qw, float64: maps points of camera i into camera j), information (6x6 float64 row-major,
// translation first, then rotation; registration/information.h), fitness, inlier_rmse_m
// (float64), iterations (int32), converged (uint8), correspondences, inliers (int32).
#pragma once

#include <string>
#include <vector>

#include "pipeline/core/types.h"
#include "pipeline/registration/information.h"

namespace recon {

struct PairEdge {
  FramePair pair;
  bool ok = false;
  std::string reason = "ok";
  std::string method = "svd";
  Rigid3d j_from_i;
  Matrix6d information = Matrix6d::Zero();
  double fitness = 0, inlier_rmse_m = 0;
  int iterations = 0;
  bool converged = false;
  int correspondences = 0, inliers = 0;
};

constexpr uint32_t kEdgeFileVersion = 1;
std::string WriteEdgeFile(const std::string& path, const std::vector<PairEdge>& edges);  // returns SHA-256
std::vector<PairEdge> ReadEdgeFile(const std::string& path);  // throws InputError(path, reason)

}  // namespace recon
