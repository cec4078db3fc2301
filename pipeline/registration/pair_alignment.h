// The rigid motion of one frame pair from its filtered 3-D correspondences: what align_pairs does
// per odometry pair and refine_bundle per accepted loop (one piece of code for both).
//
// The closed-form SVD fit iterated to an MSE threshold (seed 000 step 9, iterative_fit.h), then
// (weighted_fit) the maximum-likelihood fit under the depth sensor's noise model on its inliers
// (anisotropic_fit.h), then optionally ICP on the two depth images initialised by it (icp.h), and
// the edge's quality: a 6x6 information matrix (translation first, then rotation; information.h),
// fitness, inlier RMSE, iterations and a converged flag (edge_file.h PairEdge).
// src: points in the source camera frame i, dst: the matched points in the target camera frame j
// (metres); the result's j_from_i maps src onto dst. A fit on too few or degenerate points gives
// ok = false with the fit's reason code; an ICP that does not converge keeps the SVD fit and says
// so in `method`. Pure and thread safe.
#pragma once

#include <string>
#include <vector>

#include "pipeline/config/options.h"
#include "pipeline/config/options.h"
#include "pipeline/core/frame.h"
#include "pipeline/io/frame_index.h"
#include "pipeline/registration/anisotropic_fit.h"
#include "pipeline/registration/edge_file.h"
#include "pipeline/registration/icp.h"
#include "pipeline/registration/iterative_fit.h"

namespace recon {

// The sensor-noise-weighted fit after the SVD loop (anisotropic_fit.h), on the SVD fit's inliers.
// Default noise: the effective noise of an RGB-D keypoint's depth is far larger than the sensor's
// random depth error (Khoshelham: 1.425e-3 z^2): depth/colour misregistration at edges,
// quantisation and residual timing error add to it (figures by coefficient:
// benchmarks/accuracy/results/2026-12-18-figures-from-comments.md). fit.noise is not an option: the
// session's sensor noise (frame index) is used.
struct WeightedFitOptions {
  bool enabled = true;
  AnisotropicFitOptions fit;
};

// Depth-only alignment of a pair whose features gave no transform (textureless views): ICP from a
// motion guess (align_pairs: the last measured step, i.e. constant velocity), first with a wide
// correspondence distance on a cloud of twice the pixel stride, then with
// icp.max_correspondence_distance_m, accepted only when the
// final fit explains enough of the source cloud closely enough.
struct IcpRescueOptions {
  double coarse_distance_m = 0.15;  // m, correspondence distance of the first ICP run
  double min_fitness = 0.6;         // share of source points with a target point within the final distance
  double max_inlier_rmse_m = 0.02;  // m, RMS distance of those
};

// Dense refinement after the feature fit.
enum class PairRefinement : uint8_t { kNone = 0, kIcp = 1 };
Choices<PairRefinement> PairRefinementChoices();  // "none" | "icp"

struct PairAlignmentOptions {
  IterativeFitOptions fit;
  WeightedFitOptions weighted_fit;
  PairRefinement refine = PairRefinement::kNone;
  IcpOptions icp;
  double information_sigma_m = 0.01;  // m, noise of one feature correspondence for the information
};

// Correspondences set aside by the correspondence stage's RANSAC kept gate that agree with the
// pair's fitted motion under the session's sensor noise model, for a second fit (align_pairs
// `readmit`). The kept gate (filters.ransac.kept_max_residual_m, 1.4 cm in the default job) keeps
// the filter stage's precision against a fixed 2 cm truth high (issue 4: >= 95 % on fr1/rpy), but
// that truth mislabels correct far matches, whose depth noise exceeds it at a few metres; the
// noise-weighted fit (weighted_fit) is the place to weigh them. A match is consistent when r = dst
// - T src has r^T C^-1 r <= max_sigmas^2 (C = PointNoiseModel::ResidualCovariance) and |r| <=
// max_residual_m. Figures: benchmarks/accuracy/results/2026-12-18-figures-from-comments.md.
struct ReadmitOptions {
  bool enabled = true;
  double max_sigmas = 3.0;       // Mahalanobis gate, sigma units, > 0
  double max_residual_m = 0.05;  // and at most this 3-D residual, m, > 0
};
// Per candidate: 1 when consistent with j_from_i. src / dst as for AlignCorrespondences.
std::vector<char> ConsistentWithMotion(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst,
                                       const Rigid3d& j_from_i, const Intrinsics& intrinsics,
                                       const PointNoiseModel& noise, const ReadmitOptions& options);

// Depth images of the pair, needed only when options.refine is kIcp (may be null otherwise).
struct PairDepth {
  const Frame* source = nullptr;
  const Frame* target = nullptr;
};

// The two extracted frames of a pair (10_frames layout, io/frame_index.h), loaded only when
// `options` refine by ICP; depth() views them (null pointers when not loaded).
struct PairFrames {
  Frame source, target;
  bool loaded = false;
  PairDepth depth() const { return loaded ? PairDepth{&source, &target} : PairDepth{}; }
};
PairFrames LoadPairFramesIfNeeded(const std::string& frames_dir, const FrameIndex& index, const FramePair& pair,
                                  const PairAlignmentOptions& options);

// intrinsics and noise: of both frames' (undistorted) images, for weighted_fit (the frame index's).
PairEdge AlignCorrespondences(const FramePair& pair, const std::vector<Eigen::Vector3d>& src,
                              const std::vector<Eigen::Vector3d>& dst, const Intrinsics& intrinsics,
                              const PointNoiseModel& noise, const PairAlignmentOptions& options,
                              const PairDepth& depth = {});

// The rescue above on the two frames' depth images (own camera frames, metres); guess_j_from_i is
// the motion to start from. ok = true with method "icp rescue" when accepted, else ok = false
// with reason "icp_rescue_rejected (...)" saying which test failed.
PairEdge RescueByIcp(const FramePair& pair, const Frame& source, const Frame& target, const Rigid3d& guess_j_from_i,
                     const IcpOptions& icp, const IcpRescueOptions& rescue);

template <class V> void Visit(V& v, WeightedFitOptions& o) {
  v("enabled", o.enabled, "", "refit the SVD inliers by maximum likelihood under the session's sensor_noise");
  v("max_iterations", o.fit.max_iterations, "", "Gauss-Newton steps", Min(1));
  v("huber_scale", o.fit.huber_scale, "", "Huber threshold on the Mahalanobis residual, sigma units (0 = none)",
    Min(0));
}
template <class V> void Visit(V& v, IcpRescueOptions& o) {
  v("coarse_distance_m", o.coarse_distance_m, "m", "correspondence distance of the first (coarse) ICP run", Positive());
  v("min_fitness", o.min_fitness, "", "accept when this share of source points has a close target point", Range(0, 1));
  v("max_inlier_rmse_m", o.max_inlier_rmse_m, "m", "accept when their RMS distance is below", Positive());
}
template <class V> void Visit(V& v, ReadmitOptions& o) {
  v("enabled", o.enabled, "",
    "refit with RANSAC's set-aside matches that agree with the first fit under the sensor noise");
  v("max_sigmas", o.max_sigmas, "sigma", "Mahalanobis gate of a set-aside match under the sensor noise model",
    Positive());
  v("max_residual_m", o.max_residual_m, "m", "and at most this 3-D residual to the first fit", Positive());
}

}  // namespace recon
