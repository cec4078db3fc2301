// Surface curvature at keypoints from a frame's organised depth image (seed 000 step 8).
//
// curvature = lambda0 / (lambda0 + lambda1 + lambda2), lambda0 <= lambda1 <= lambda2 the
// eigenvalues of the covariance of the neighbours within radius_m (3-D distance) of the keypoint's
// point: 0 on a plane, up to 1/3 for isotropic scatter (PCL's "surface variation").
// The neighbours are searched in the organised image rather than a k-d tree: the window of
// half-size ceil(radius_m * f / z) px around the keypoint's pixel, visited with a stride so that at
// most max_samples_per_axis rows and columns are read (bounded work per keypoint whatever the
// depth), and only samples within radius_m in 3-D are used. The keypoint's point is its nearest
// pixel back-projected with that pixel's depth.
// Computed once per frame and shared by every pair of that frame. NaN when the keypoint's pixel
// is outside the image or has no depth, or fewer than min_neighbors samples qualify.
// depth_m: CV_32FC1 metres, 0 / non-finite = invalid, registered to the keypoint image (else
// InputError). Pure function, thread safe.
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <vector>

#include "pipeline/core/camera.h"
#include "pipeline/correspondence/filters.h"

namespace recon {

std::vector<float> ComputeKeypointCurvatures(const cv::Mat& depth_m, const Intrinsics& intrinsics,
                                             const std::vector<Eigen::Vector2f>& pixels,
                                             const CurvatureFilterOptions& opts);

}  // namespace recon
