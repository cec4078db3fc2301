// Global registration: a rigid transform between two clouds without an initial guess (seed 001
// feature-point images with large motion; laser scans turned far about the vertical axis).
// PCL inside, registration/global_registration.cc; this header has no PCL types.
//
// Steps:
//  1. Both clouds voxel-downsampled (voxel_size_m > 0; VoxelDownsample of cloud.h), normals by PCA
//     of the neighbours within normal_radius_m, oriented towards the viewpoint (the cloud's
//     centroid or its sensor origin, see NormalViewpoint).
//  2. FPFH descriptors (Rusu et al. 2009, pcl::FPFHEstimation) within feature_radius_m.
//  3. Correspondences: each source descriptor's nearest target descriptor (exact k-d tree in the
//     33-D histogram space); with mutual_filter only pairs that are each other's nearest.
//  4. RANSAC over the correspondences (our own loop on core/rigid_fit, seeded, so it is
//     deterministic and reentrant, unlike PCL's rand()-based SampleConsensusPrerejective): samples
//     of 3 correspondences; a sample is rejected before fitting unless every pair of its edge
//     lengths agrees to edge_similarity (polygonal prerejection, Buch et al. 2013); the fit is scored
//     by the correspondences within inlier_distance_m; the best hypothesis is refitted on its
//     inliers. Stops after max_iterations samples or once the inlier set makes further samples
//     pointless at confidence (the usual adaptive bound).
//  5. ICP refinement (icp.h, RefineIcp with options.icp) on the given (not downsampled) clouds,
//     initialised by the RANSAC transform, when refine_icp.
// Frames: source and target in their own frames; the result is target_from_source, metres.
// Success: status "ok" when the RANSAC hypothesis has >= min_inliers correspondence inliers and
// (after ICP, if run) the ICP fitness is >= min_fitness. Otherwise target_from_source is the best
// hypothesis found (identity when none) and status says why; never throws on bad geometry.
// Thread safe (no shared state); single-threaded; deterministic for a given seed.
#pragma once

#include <cstdint>
#include <string>

#include "pipeline/config/options.h"
#include "pipeline/core/types.h"
#include "pipeline/registration/cloud.h"
#include "pipeline/registration/icp.h"

namespace recon {

// Where the normals of step 1 point: kCentroid (towards the cloud's centroid: the same for any rigid
// motion of the same points, so the descriptors do not depend on where the sensor stood; for sparse
// feature sets) or kOrigin (towards the sensor at the frame's origin; for scans of surfaces, whose
// centroid may lie on a surface, e.g. the ground of an outdoor scan).
enum class NormalViewpoint : uint8_t { kCentroid = 0, kOrigin = 1 };
Choices<NormalViewpoint> NormalViewpointChoices();  // "centroid" | "origin"

struct GlobalRegistrationOptions {
  double voxel_size_m = 0.0;      // voxel downsampling before the features, m; 0 = off; >= 0
  double normal_radius_m = 0.3;   // neighbourhood of the normals, m; > 0
  double feature_radius_m = 0.6;  // FPFH neighbourhood, m; > normal_radius_m
  NormalViewpoint normal_viewpoint = NormalViewpoint::kCentroid;
  bool mutual_filter = false;       // keep only mutually nearest descriptor pairs
  double inlier_distance_m = 0.05;  // RANSAC inlier threshold, m; > 0
  double edge_similarity = 0.9;     // polygonal prerejection: min ratio of corresponding edge lengths; (0, 1)
  int max_iterations = 100000;      // RANSAC samples at most; >= 1
  double confidence = 0.9999;       // adaptive stop: P(an all-inlier sample was drawn); (0, 1)
  int min_inliers = 8;              // success needs at least this many correspondence inliers; >= 3
  int seed = 1;                     // RANSAC random seed
  bool refine_icp = true;           // ICP on the full clouds after RANSAC
  double min_fitness = 0.3;         // success needs an ICP fitness at least this (when refine_icp); [0, 1]
  IcpOptions icp;                   // the refinement (icp.cloud is not used: clouds are given)
  // Throws ConfigError naming "global_registration.<field>" and the value (icp.Check() too).
  void Check() const;
};

struct GlobalRegistrationResult {
  bool success = false;
  std::string status;                 // "ok" | "too_few_points" | "no_hypothesis" | "too_few_inliers" | "low_fitness"
  Rigid3d target_from_source;         // final (after ICP when run)
  Rigid3d ransac_target_from_source;  // the RANSAC transform (ICP's initial guess)
  int num_source_keypoints = 0;       // downsampled points with a descriptor
  int num_target_keypoints = 0;
  int num_correspondences = 0;   // descriptor pairs given to RANSAC
  int num_inliers = 0;           // RANSAC correspondence inliers of the final hypothesis
  int ransac_iterations = 0;     // samples drawn
  IcpResult icp;                 // the refinement (default when not run)
  double feature_seconds = 0.0;  // steps 1-3 wall time, s
  double ransac_seconds = 0.0;   // step 4
  double icp_seconds = 0.0;      // step 5
};

GlobalRegistrationResult RegisterGlobal(const RegistrationCloud& source, const RegistrationCloud& target,
                                        const GlobalRegistrationOptions& options);

template <class V> void Visit(V& v, GlobalRegistrationOptions& o) {
  v("voxel_size_m", o.voxel_size_m, "m", "voxel downsampling before the features (0 = off)", Min(0));
  v("normal_radius_m", o.normal_radius_m, "m", "neighbourhood of the normals", Positive());
  v("feature_radius_m", o.feature_radius_m, "m", "FPFH neighbourhood", Positive());
  v("normal_viewpoint", o.normal_viewpoint, "", "normals point towards", NormalViewpointChoices());
  v("mutual_filter", o.mutual_filter, "", "keep only mutually nearest descriptor pairs");
  v("inlier_distance_m", o.inlier_distance_m, "m", "RANSAC inlier threshold", Positive());
  v("edge_similarity", o.edge_similarity, "", "prerejection: min ratio of corresponding edge lengths",
    Range(1e-6, 0.999999));
  v("max_iterations", o.max_iterations, "", "RANSAC samples at most", Min(1));
  v("confidence", o.confidence, "", "adaptive RANSAC stop confidence", Range(1e-6, 0.999999999));
  v("min_inliers", o.min_inliers, "", "success needs this many correspondence inliers", Min(3));
  v("seed", o.seed, "", "RANSAC random seed");
  v("refine_icp", o.refine_icp, "", "ICP refinement after RANSAC");
  v("min_fitness", o.min_fitness, "", "success needs this ICP fitness", Range(0, 1));
  v.Section("icp", o.icp, "the ICP refinement");
}

}  // namespace recon
