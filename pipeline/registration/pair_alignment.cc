#include "pipeline/registration/pair_alignment.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <fmt/format.h>

#include "pipeline/core/error.h"
#include "pipeline/registration/information.h"

namespace recon {

Choices<PairRefinement> PairRefinementChoices() {
  return {{"none", PairRefinement::kNone}, {"icp", PairRefinement::kIcp}};
}

PairFrames LoadPairFramesIfNeeded(const std::string& frames_dir, const FrameIndex& index, const FramePair& pair,
                                  const PairAlignmentOptions& options) {
  PairFrames f;
  if (options.refine != PairRefinement::kIcp) return f;
  f.source = LoadExtractedFrame(frames_dir, index, index.frames[pair.i]);
  f.target = LoadExtractedFrame(frames_dir, index, index.frames[pair.j]);
  f.loaded = true;
  return f;
}

PairEdge AlignCorrespondences(const FramePair& pair, const std::vector<Eigen::Vector3d>& src,
                              const std::vector<Eigen::Vector3d>& dst, const Intrinsics& intrinsics,
                              const PointNoiseModel& noise, const PairAlignmentOptions& o, const PairDepth& depth) {
  PairEdge e;
  e.pair = pair;
  e.correspondences = static_cast<int>(src.size());
  const IterativeFitResult fit = FitRigidIterative(src, dst, o.fit);
  e.iterations = fit.iterations;
  e.inliers = fit.num_inliers;
  if (fit.status == IterativeFitStatus::kTooFewPoints || fit.status == IterativeFitStatus::kDegenerate) {
    e.reason = ToString(fit.status);
    return e;
  }
  e.ok = true;
  e.reason = "ok";
  e.converged = fit.ok();
  e.j_from_i = fit.target_from_source;
  e.inlier_rmse_m = std::sqrt(fit.mse_m2);
  e.fitness = src.empty() ? 0.0 : static_cast<double>(fit.num_inliers) / src.size();
  e.information = PointToPointInformation(src, e.j_from_i, o.information_sigma_m, fit.inlier_mask);
  if (o.weighted_fit.enabled) {
    AnisotropicFitOptions wo = o.weighted_fit.fit;
    wo.noise = noise;
    const AnisotropicFitResult w = FitRigidAnisotropic(src, dst, intrinsics, e.j_from_i, wo, fit.inlier_mask);
    if (w.ok) {
      e.method = "svd+weighted";
      e.j_from_i = w.target_from_source;
      e.iterations += w.iterations;
    }
  }
  if (o.refine == PairRefinement::kIcp) {
    if (!depth.source || !depth.target) throw InputError("pair_alignment", "refine = icp needs the depth images");
    const IcpResult icp = RefineIcpDepth(depth.source->depth_m, depth.source->intrinsics, depth.target->depth_m,
                                         depth.target->intrinsics, e.j_from_i, o.icp);
    if (icp.status == "converged" || icp.status == "max_iterations") {
      e.method = "svd+icp";
      e.j_from_i = icp.target_from_source;
      e.converged = icp.converged;
      e.fitness = icp.fitness;
      e.inlier_rmse_m = icp.inlier_rmse_m;
      e.iterations += icp.iterations;
      e.information = icp.information;
    } else {
      e.method = "svd (icp " + icp.status + ")";
    }
  }
  return e;
}

std::vector<char> ConsistentWithMotion(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst,
                                       const Rigid3d& j_from_i, const Intrinsics& intrinsics,
                                       const PointNoiseModel& noise, const ReadmitOptions& options) {
  RECON_CHECK(src.size() == dst.size());
  std::vector<char> ok(src.size(), 0);
  const Eigen::Matrix3d R = j_from_i.rotation.toRotationMatrix();
  const double gate2 = options.max_sigmas * options.max_sigmas;
  for (size_t k = 0; k < src.size(); ++k) {
    const Eigen::Vector3d r = dst[k] - j_from_i * src[k];
    if (!(r.norm() <= options.max_residual_m)) continue;
    const Eigen::LDLT<Eigen::Matrix3d> ldlt(noise.ResidualCovariance(src[k], dst[k], R, intrinsics));
    if (ldlt.info() != Eigen::Success) continue;
    ok[k] = r.dot(ldlt.solve(r)) <= gate2;
  }
  return ok;
}

PairEdge RescueByIcp(const FramePair& pair, const Frame& source, const Frame& target, const Rigid3d& guess,
                     const IcpOptions& icp, const IcpRescueOptions& rescue) {
  PairEdge e;
  e.pair = pair;
  IcpOptions coarse = icp;  // wide correspondences on a sparser cloud: the guess may be centimetres off
  coarse.max_correspondence_distance_m = std::max(rescue.coarse_distance_m, icp.max_correspondence_distance_m);
  coarse.cloud.pixel_stride = 2 * icp.cloud.pixel_stride;
  const IcpResult c =
      RefineIcpDepth(source.depth_m, source.intrinsics, target.depth_m, target.intrinsics, guess, coarse);
  const IcpResult f =
      RefineIcpDepth(source.depth_m, source.intrinsics, target.depth_m, target.intrinsics, c.target_from_source, icp);
  if (f.status != "converged" && f.status != "max_iterations") {
    e.reason = "icp_rescue_rejected (" + f.status + ")";
  } else if (f.fitness < rescue.min_fitness || f.inlier_rmse_m > rescue.max_inlier_rmse_m) {
    e.reason = fmt::format("icp_rescue_rejected (fitness {:.2f}, rmse {:.4f} m)", f.fitness, f.inlier_rmse_m);
  } else {
    e.ok = true;
    e.reason = "ok";
  }
  e.method = "icp rescue";
  e.j_from_i = e.ok ? f.target_from_source : guess;
  e.converged = f.converged;
  e.fitness = f.fitness;
  e.inlier_rmse_m = f.inlier_rmse_m;
  e.iterations = c.iterations + f.iterations;
  e.inliers = f.num_inliers;
  e.information = e.ok ? f.information : Matrix6d::Zero();
  return e;
}

}  // namespace recon
