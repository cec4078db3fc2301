// ICP refinement of a pairwise transform (PCL inside, registration/icp_pcl.cc; this header has no
// PCL types). Initialised by the feature-based transform; three cost functions:
//   kPointToPoint  pcl::IterativeClosestPoint (SVD step)
//   kPointToPlane  pcl::IterativeClosestPointWithNormals (linearised point-to-plane LLS step)
//   kGeneralized   pcl::GeneralizedIterativeClosestPoint (plane-to-plane, Segal et al. 2009)
// and the slam6d "metascan" variant (seed 001): a frame registered against the union of the
// clouds registered so far, in world coordinates.
//
// Frames: source and target clouds are each in their own camera frame; the result is
// target_from_source (j_from_i for a pair (i, j)), metres. Metascan: source in its camera frame,
// the registered clouds in world; the result is world_from_source.
// After the PCL loop the result is scored here, identically for all methods: every source point
// transformed by the result is matched to its nearest target point; inliers are matches within
// max_correspondence_distance_m. fitness = inliers / source points, inlier RMSE over inliers, and
// the information matrix (registration/information.h convention: translation first) is the
// point-to-plane Hessian over the inliers when the target has normals, else point-to-point,
// scaled down to information_max_points inliers.
// Nearest neighbours: point-to-point and point-to-plane find correspondences (and the score
// above) with an exact fixed-radius hash grid (radius max_correspondence_distance_m) instead of
// PCL's FLANN tree, whose per-query OpenMP region made ICP ~6x slower; GICP keeps PCL's tree.
// Thread safe: each call builds its own PCL objects; single-threaded.
// Failure: never throws on bad geometry; converged = false and status says why.
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "pipeline/config/options.h"
#include "pipeline/core/camera.h"
#include "pipeline/core/types.h"
#include "pipeline/registration/cloud.h"
#include "pipeline/registration/information.h"

namespace recon {

enum class IcpMethod : uint8_t { kPointToPoint = 0, kPointToPlane = 1, kGeneralized = 2 };
Choices<IcpMethod> IcpMethodChoices();  // "point_to_point" | "point_to_plane" | "generalized"

struct IcpOptions {
  IcpMethod method = IcpMethod::kPointToPlane;  // cost function
  double max_correspondence_distance_m =
      0.05;                 // pairs farther apart are ignored (and are outliers in the score), m; > 0
  int max_iterations = 30;  // ICP iterations (outer loop for GICP); >= 1
  // Stop when the last iteration moved less than: squared translation <= this (m^2) and
  // 1 - cos(rotation angle) <= this. GICP: translation <= sqrt(this) m, rotation <= sqrt(2 * this) rad.
  double transformation_epsilon = 1e-10;
  double fitness_epsilon =
      1e-7;                   // stop when the relative change of the correspondence MSE is below this (not GICP); >= 0
  int gicp_k_neighbors = 20;  // GICP: neighbours for the per-point covariances; >= 3
  double information_sigma_m = 0.01;  // noise of one residual for the information matrix, m; > 0
  // The information counts at most this many inliers as independent (scaled by max / inliers):
  // dense neighbouring residuals share their errors, and 19k points at 1 cm would claim a
  // sub-millimetre edge. 0 = no cap.
  int information_max_points = 300;
  DepthCloudOptions cloud;  // how depth images become clouds (stride, voxel size, normals)
  // Throws ConfigError naming "icp.<field>" and the value (cloud.Check() too).
  void Check() const;
};

struct IcpResult {
  bool converged = false;      // PCL's criteria met before max_iterations (hitting the limit is not convergence)
  std::string status;          // "converged" | "max_iterations" | "no_correspondences" | "too_few_points" | "failed"
  Rigid3d target_from_source;  // refined (the initial guess when nothing was computed)
  int iterations = 0;          // ICP iterations run
  double fitness = 0.0;        // inlier fraction of the source points, [0, 1]
  double inlier_rmse_m = 0.0;  // RMS of inlier nearest-neighbour distances, m
  int num_inliers = 0;
  int num_source_points = 0;  // after sampling / voxel filtering
  int num_target_points = 0;
  Matrix6d information = Matrix6d::Zero();  // translation first; see registration/information.h
};

// Clouds in their own frames. Point-to-plane needs target normals (computed here with 10
// nearest neighbours when the target has none). Fewer than 10 points on either side: status
// "too_few_points".
IcpResult RefineIcp(const RegistrationCloud& source, const RegistrationCloud& target,
                    const Rigid3d& initial_target_from_source, const IcpOptions& options);

// Depth images (CV_32FC1 metres, 0 = invalid) of the source and target frames, each with its
// intrinsics; clouds are built with options.cloud. Throws InputError on a bad depth image.
IcpResult RefineIcpDepth(const cv::Mat& source_depth_m, const Intrinsics& source_intrinsics,
                         const cv::Mat& target_depth_m, const Intrinsics& target_intrinsics,
                         const Rigid3d& initial_target_from_source, const IcpOptions& options);

// The score above (fitness, inlier RMSE, information) of a given transform, without iterating:
// e.g. to compare a reference transform with an ICP result on the same clouds and radius.
// Point-to-plane (options.method) estimates target normals as RefineIcp does.
IcpResult ScoreAlignment(const RegistrationCloud& source, const RegistrationCloud& target,
                         const Rigid3d& target_from_source, const IcpOptions& options);

// Metascan (seed 001): registers source (camera frame) against the union of registered_world
// clouds (world frame), voxel-downsampled with options.cloud.voxel_size_m when > 0. The result's
// target_from_source is world_from_source.
IcpResult RefineIcpMetascan(const RegistrationCloud& source, const std::vector<RegistrationCloud>& registered_world,
                            const Rigid3d& initial_world_from_source, const IcpOptions& options);

template <class V> void Visit(V& v, IcpOptions& o) {
  v("method", o.method, "", "ICP cost", IcpMethodChoices());
  v("max_correspondence_distance_m", o.max_correspondence_distance_m, "m", "pairs farther apart are ignored",
    Positive());
  v("max_iterations", o.max_iterations, "", "ICP iterations", Min(1));
  v("transformation_epsilon", o.transformation_epsilon, "", "stop when the last step moved less", Min(0));
  v("fitness_epsilon", o.fitness_epsilon, "", "stop when the MSE changes relatively less", Min(0));
  v("gicp_k_neighbors", o.gicp_k_neighbors, "", "GICP covariance neighbours", Min(3));
  v("information_sigma_m", o.information_sigma_m, "m", "noise of one ICP residual for the information", Positive());
  v("information_max_points", o.information_max_points, "",
    "the information counts at most this many inliers (0 = all)", Min(0));
  v.Section("cloud", o.cloud, "how depth images become clouds");
}

}  // namespace recon
