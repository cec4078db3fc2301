// Targetless camera / range-sensor extrinsic calibration (issue 19, seed 002): camera_from_lidar
// (p_cam = T p_lidar; camera x right, y down, z forward; metres) from natural features of one or
// more frames of one rig, starting from an initial guess.
//
// Both methods work on undistorted images (PrepareCalibrationFrame undistorts with the camera's
// distortion and keeps K, as OpenCalib does) and on the same features:
//  - image edges: Canny on the Gaussian-blurred grey image with hysteresis thresholds at quantiles
//    of the gradient magnitude (so any exposure works), and their Euclidean distance transform;
//  - laser edges: foreground points of depth discontinuities in the scan's range image
//    (sources/range_image.h): a point whose neighbour along the scan line lies at least
//    max(edge_jump_m, edge_jump_ratio * range) farther (across lines: edge_jump_ratio_across_lines);
//    the edge point is placed halfway between the two beams at the foreground range, and the
//    background neighbour is kept for the edge's image orientation.
// Methods:
//  - "edges" (default): a rotation grid search around the start (coarse_range_deg / coarse_step_deg,
//    scored by the truncated mean edge distance over all frames), then Ceres on all frames jointly:
//    residual = distance transform (bicubic) at each projected laser edge point, Cauchy loss, over
//    the scales in `scales_px` (the distance capped at 3 scales). Parameters: a rotation applied
//    to the rotated laser points (angle-axis, camera frame, about the laser origin) and the
//    translation. Standard deviations from the final Gauss-Newton Hessian J^T J scaled by the
//    residual variance; a direction whose normalised Hessian eigenvalue (rotations times the
//    median edge depth) is below unconstrained_ratio of the largest gives a warning; each frame is
//    re-solved alone from the joint estimate (per-frame consistency).
//  - "paper" (Dahinden): laser edge points and Harris corners of the bearing-angle image are
//    projected with the start; a weighted 2-D ICP per frame registers them to the Canny edge
//    pixels and Harris corners of the image, each step a homography by weighted DLT (w_i =
//    |cos| of the angle between the image gradient at the match and the projected depth gradient);
//    the registered 2-D/3-D pairs of all frames give the projection matrix by DLT and R, C from it;
//    then RANSAC PnP (cv::solvePnPRansac, K known) over the same pairs gives the result.
//  - "mi" (Pandey et al. 2012): mutual information between the laser intensity (rank-normalised per frame)
//    and the grey level of the undistorted image at the projected points (nearest pixel), from a
//    mi_bins x mi_bins joint histogram smoothed by a Gaussian of mi_smoothing_bins, less the Miller-Madow bias
//    of that estimate (mi_bias_correction: it depends on the number of points in view), optionally without the
//    points hidden from the camera behind nearer ones (mi_occlusion_cell_px); the sum over frames is
//    maximised by a rotation grid about the laser origin (camera frame, +-mi_range_deg in mi_step_deg), refined
//    mi_refinements times at a quarter of the step; the translation is held unless mi_translation_range_m > 0
//    (then a translation grid and a second rotation refinement follow). Only points within mi_max_range_m
//    count: far returns are sparse, dim and land on few pixels. It needs the scan's intensity channel. No
//    standard deviations (the score is not a likelihood); each frame is re-searched alone from the joint
//    estimate (per-frame consistency).
// RGB-D sessions whose depth is not registered to colour (7-Scenes): the depth camera plays the range
// sensor (PrepareDepthCalibrationFrame): its depth discontinuities are the edge points, the transform is
// colour_from_depth, and with focal: estimated (auto for RGB-D) the colour camera's focal length is a
// seventh parameter (fx and fy scaled together; the principal point kept), since only the depth
// camera's intrinsics are known there.
// Deterministic: no random numbers except OpenCV's RANSAC, which seeds its own fixed generator.
#pragma once

#include <Eigen/Core>
#include <array>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "pipeline/config/job.h"
#include "pipeline/config/options.h"
#include "pipeline/core/camera.h"
#include "pipeline/sources/laser_scan.h"

namespace recon {

struct ExtrinsicCalibrationOptions {
  std::string method = "edges";                // edges | paper | mi
  double blur_sigma_px = 1.5;                  // Gaussian blur before Canny, px
  double canny_high_quantile = 0.90;           // hysteresis high threshold: this quantile of the gradient magnitude
  double canny_low_ratio = 0.4;                // low threshold = ratio * high
  double edge_jump_m = 0.3;                    // laser edges: minimum depth jump, m
  double edge_jump_ratio = 0.1;                // ... or this share of the range when larger (along a scan line)
  double edge_jump_ratio_across_lines = 0.5;   // ... between neighbouring lines (0 = along lines only)
  double min_depth_m = 1.0;                    // laser points nearer to the camera are ignored, m
  double coarse_range_deg = 5.0;               // edges: grid search half-width per rotation axis, deg (0 = none)
  double coarse_step_deg = 1.0;                // edges: grid step, deg
  std::vector<double> scales_px = {20, 8, 3};  // edges: Cauchy scales of the successive solves, px
  int max_iterations = 50;                     // edges: Ceres iterations per scale
  // Divide the edge distance by its local mean (window density_window_px) times its global median, so that
  // regions dense with texture edges do not attract the projected laser edges; 0 = raw distances.
  double density_window_px = 0;
  int rotation_only_scales = 0;         // edges: the first this many scales keep the translation fixed
  double translation_prior_m = 0;       // edges: sigma of a prior keeping the translation at the start, m (0 = none)
  double unconstrained_ratio = 5e-3;    // edges: warning threshold on the normalised Hessian eigenvalues
  int harris_max_corners = 400;         // paper: Harris corners per image (and per bearing-angle image)
  double harris_quality = 0.01;         // paper: corner quality relative to the best
  int icp_iterations = 30;              // paper: 2-D ICP iterations per frame
  double icp_max_distance_px = 60;      // paper: first ICP gate, px (then 2.5 x the median match distance)
  double ransac_reprojection_px = 5;    // paper: PnP RANSAC inlier threshold, px
  int ransac_iterations = 2000;         // paper: PnP RANSAC iterations
  int mi_bins = 32;                     // mi: joint histogram bins per axis (intensity rank, grey level)
  double mi_smoothing_bins = 1.0;       // mi: Gaussian sigma of the joint histogram's smoothing, bins
  bool mi_bias_correction = true;       // mi: subtract the Miller-Madow estimate of the histogram's bias
  double mi_edge_weight = 0;            // mi: score = MI * (edge distance at the start / at T)^this (0 = MI alone)
  double mi_occlusion_cell_px = 0;      // mi: occlusion test cell size, px (0 = every point in view counts)
  double mi_max_range_m = 25;           // mi: laser points farther from the laser are ignored, m
  double mi_range_deg = 5;              // mi: rotation grid half-width per axis, deg
  double mi_step_deg = 0.5;             // mi: rotation grid step, deg
  int mi_refinements = 2;               // mi: finer grids (step / 4, half-width = the previous step)
  double mi_translation_range_m = 0;    // mi: translation grid half-width per axis, m (0 = translation held)
  double mi_translation_step_m = 0.02;  // mi: translation grid step, m
  // RGB-D sessions (the depth camera as the range sensor):
  std::string focal = "auto";           // auto (estimated for RGB-D, fixed for rigs) | fixed | estimated (edges only)
  double depth_edge_jump_m = 0.05;      // depth edges: minimum depth jump to a 4-neighbour, m
  double depth_edge_jump_ratio = 0.05;  // ... or this share of the depth when larger
  double depth_min_m = 0.3;             // RGB-D: points nearer to the colour camera are ignored, m
  double focal_search = 0.15;           // RGB-D with the focal estimated: coarse search of +- this share, 1% steps
  int depth_frames = 10;                // RGB-D: frames used, evenly spaced over the session's selected frames
  // Throws ConfigError naming "<prefix><field>".
  void Check(const std::string& prefix = "") const;
};
template <class V> void Visit(V& v, ExtrinsicCalibrationOptions& o) {
  v("method", o.method, "",
    "edges (multi-frame edge alignment, Ceres), paper (Dahinden: 2-D ICP, DLT, RANSAC PnP) or mi (mutual information "
    "of laser intensity and image grey level, grid search)",
    OneOf({"edges", "paper", "mi"}));
  v("blur_sigma_px", o.blur_sigma_px, "px", "Gaussian blur of the image before Canny", Min(0));
  v("canny_high_quantile", o.canny_high_quantile, "", "Canny high threshold as a quantile of the gradient magnitude",
    Range(0.5, 0.999));
  v("canny_low_ratio", o.canny_low_ratio, "", "Canny low threshold / high threshold", Range(0.05, 1));
  v("edge_jump_m", o.edge_jump_m, "m", "laser depth edges: minimum range jump to a neighbour", Positive());
  v("edge_jump_ratio", o.edge_jump_ratio, "", "laser depth edges: minimum jump as a share of the range", Min(0));
  v("edge_jump_ratio_across_lines", o.edge_jump_ratio_across_lines, "",
    "laser depth edges: minimum jump between neighbouring scan lines as a share of the range (0 = not used)", Min(0));
  v("min_depth_m", o.min_depth_m, "m", "laser points nearer to the camera are ignored", Min(0));
  v("coarse_range_deg", o.coarse_range_deg, "deg", "edges: rotation grid search half-width per axis (0 = none)",
    Range(0, 30));
  v("coarse_step_deg", o.coarse_step_deg, "deg", "edges: rotation grid step", Range(0.05, 10));
  v("scales_px", o.scales_px, "px", "edges: Cauchy loss scales of the successive solves (coarse to fine)");
  v("max_iterations", o.max_iterations, "iterations", "edges: Ceres iterations per scale", Min(1));
  v("density_window_px", o.density_window_px, "px",
    "edges: normalise the edge distance by its local mean over this window (0 = raw distance transform)", Min(0));
  v("rotation_only_scales", o.rotation_only_scales, "scales",
    "edges: the first this many scales solve the rotation only (translation fixed at the start)", Min(0));
  v("translation_prior_m", o.translation_prior_m, "m",
    "edges: sigma of a prior on the translation at the start (weighted like all edge points moving 1 px per sigma; "
    "0 = none)",
    Min(0));
  v("unconstrained_ratio", o.unconstrained_ratio, "",
    "edges: warn when a normalised Hessian eigenvalue is below this share of the largest", Range(0, 1));
  v("harris_max_corners", o.harris_max_corners, "corners", "paper: Harris corners per image", Min(1));
  v("harris_quality", o.harris_quality, "", "paper: Harris corner quality relative to the best", Range(1e-6, 1));
  v("icp_iterations", o.icp_iterations, "iterations", "paper: 2-D ICP iterations per frame", Min(1));
  v("icp_max_distance_px", o.icp_max_distance_px, "px", "paper: first ICP match gate", Positive());
  v("ransac_reprojection_px", o.ransac_reprojection_px, "px", "paper: PnP RANSAC inlier threshold", Positive());
  v("ransac_iterations", o.ransac_iterations, "iterations", "paper: PnP RANSAC iterations", Min(1));
  v("mi_bins", o.mi_bins, "bins", "mi: joint histogram bins per axis", Range(4, 256));
  v("mi_smoothing_bins", o.mi_smoothing_bins, "bins", "mi: Gaussian sigma of the joint histogram smoothing (0 = none)",
    Min(0));
  v("mi_bias_correction", o.mi_bias_correction, "",
    "mi: subtract the Miller-Madow bias of the histogram estimate (it grows as points leave the view)");
  v("mi_edge_weight", o.mi_edge_weight, "",
    "mi: combine with the edges score: MI times (mean edge distance at the start / at the candidate)^this (0 = MI "
    "alone)",
    Min(0));
  v("mi_occlusion_cell_px", o.mi_occlusion_cell_px, "px",
    "mi: drop points more than max(0.5 m, 10 %) behind the nearest point of their image cell of this size (hidden "
    "from the camera; 0 = off)",
    Min(0));
  v("mi_max_range_m", o.mi_max_range_m, "m", "mi: laser points farther from the laser are ignored", Positive());
  v("mi_range_deg", o.mi_range_deg, "deg", "mi: rotation grid half-width per axis", Range(0, 30));
  v("mi_step_deg", o.mi_step_deg, "deg", "mi: rotation grid step", Range(0.01, 10));
  v("mi_refinements", o.mi_refinements, "grids", "mi: finer rotation grids, each at a quarter of the step",
    Range(0, 6));
  v("mi_translation_range_m", o.mi_translation_range_m, "m",
    "mi: translation grid half-width per axis (0 = the start's translation is kept)", Range(0, 2));
  v("mi_translation_step_m", o.mi_translation_step_m, "m", "mi: translation grid step", Range(0.001, 1));
  v("focal", o.focal, "",
    "edges: auto (estimated for RGB-D sessions, fixed for rigs), fixed or estimated: the camera's focal length "
    "(fx, fy scaled together) as a seventh parameter",
    OneOf({"auto", "fixed", "estimated"}));
  v("depth_edge_jump_m", o.depth_edge_jump_m, "m", "RGB-D depth edges: minimum depth jump to a neighbour", Positive());
  v("depth_edge_jump_ratio", o.depth_edge_jump_ratio, "", "RGB-D depth edges: minimum jump as a share of the depth",
    Min(0));
  v("depth_min_m", o.depth_min_m, "m", "RGB-D: depth points nearer to the colour camera are ignored", Min(0));
  v("focal_search", o.focal_search, "", "edges with the focal estimated: coarse search over +- this share (1% steps)",
    Range(0, 0.5));
  v("depth_frames", o.depth_frames, "frames", "RGB-D: frames used, evenly spaced over the session's frames", Min(1));
}

// The options for an RGB-D session (the depth camera as the range sensor): min_depth_m from depth_min_m,
// focal auto -> estimated.
ExtrinsicCalibrationOptions DepthSensorOptions(const ExtrinsicCalibrationOptions& o);

struct LaserEdgePoint {
  Eigen::Vector3d point;       // foreground point, laser frame, m
  Eigen::Vector3d background;  // the farther neighbour across the jump, laser frame, m
};

// One frame ready for calibration.
struct CalibrationFrame {
  std::string name;
  Intrinsics camera;                          // pinhole (the distortion was applied to the image), width/height set
  cv::Mat grey;                               // CV_8UC1, undistorted
  cv::Mat edges;                              // CV_8UC1, 255 = Canny edge
  cv::Mat distance_px;                        // CV_32FC1, distance to the nearest edge pixel, px
  cv::Mat gradient_angle;                     // CV_32FC1, image gradient orientation, rad
  std::vector<Eigen::Vector3d> laser_points;  // every valid laser point (for pictures), laser frame
  std::vector<float> laser_range;             // their ranges, m
  std::vector<LaserEdgePoint> laser_edges;
  std::vector<Eigen::Vector3d> laser_corners;  // paper: Harris corners of the bearing-angle image, laser frame
  // mi: the valid laser points of a scan with an intensity channel (laser frame) and their intensities.
  std::vector<Eigen::Vector3f> intensity_points;
  std::vector<float> intensity;
};

// RGB-D: depth_m CV_32FC1 metres along the depth camera's axis (0 = invalid) of depth_camera (pinhole);
// the edge points are the foreground pixels of 4-neighbour jumps above max(depth_edge_jump_m,
// depth_edge_jump_ratio * z), placed halfway towards the background pixel at the foreground depth, in the
// depth camera's frame. camera: the colour camera (its start; the image's size).
CalibrationFrame PrepareDepthCalibrationFrame(const std::string& name, const cv::Mat& image, const Intrinsics& camera,
                                              const cv::Mat& depth_m, const Intrinsics& depth_camera,
                                              const ExtrinsicCalibrationOptions& o);

// image: CV_8UC1 or CV_8UC3 (BGR) of camera.width x camera.height (a 0 size in camera is taken from the
// image). laser: the range image layout of the scan (rings for multi-beam sensors).
CalibrationFrame PrepareCalibrationFrame(const std::string& name, const cv::Mat& image, const Intrinsics& camera,
                                         const LaserScan& scan, const LaserImageOptions& laser,
                                         const ExtrinsicCalibrationOptions& o);

struct CalibrationFrameResult {
  std::string name;
  int laser_edges_in_view = 0;          // at the estimate
  double initial_mean_distance_px = 0;  // mean (capped at 3 x the finest scale) edge distance at the start
  double final_mean_distance_px = 0;    // ... at the estimate
  double inlier_share = 0;              // share of edge points within the finest scale
  double alone_rotation_deg = 0;        // edges: the frame solved alone vs the joint estimate
  double alone_translation_m = 0;
  std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> matches;  // (laser edge projected, nearest image edge) px
};

struct CalibrationResult {
  std::string method;
  Eigen::Matrix4d initial = Eigen::Matrix4d::Identity();
  Eigen::Matrix4d camera_from_lidar = Eigen::Matrix4d::Identity();
  std::array<double, 6> stddev{0, 0, 0, 0, 0, 0};  // rotation about camera x, y, z (deg), translation x, y, z (m)
  bool converged = false;
  std::string status;          // why not converged / a summary
  double rms_residual_px = 0;  // final RMS residual over the used points
  int residuals = 0;           // used points / pairs
  std::vector<CalibrationFrameResult> frames;
  std::vector<std::string> warnings;
  // edges: eigenvalues of the normalised Hessian (rotations times the median edge depth) over the largest,
  // ascending; the warning compares the smallest with unconstrained_ratio.
  std::array<double, 6> constraint_ratios{0, 0, 0, 0, 0, 0};
  // The camera's focal length over the frames' (1 unless focal is estimated) and its standard deviation.
  bool focal_estimated = false;
  double focal_scale = 1;
  double focal_scale_stddev = 0;
};

CalibrationResult CalibrateExtrinsics(const std::vector<CalibrationFrame>& frames, const Eigen::Matrix4d& initial,
                                      const ExtrinsicCalibrationOptions& o);
CalibrationResult CalibrateEdges(const std::vector<CalibrationFrame>& frames, const Eigen::Matrix4d& initial,
                                 const ExtrinsicCalibrationOptions& o);
CalibrationResult CalibratePaper(const std::vector<CalibrationFrame>& frames, const Eigen::Matrix4d& initial,
                                 const ExtrinsicCalibrationOptions& o);
// Throws InputError naming the frame when its scan had no intensity.
CalibrationResult CalibrateMutualInformation(const std::vector<CalibrationFrame>& frames,
                                             const Eigen::Matrix4d& initial, const ExtrinsicCalibrationOptions& o);
// edges' coarse score of one frame under T: the mean edge distance (capped at 3 x the first scale) of the laser
// edge points in view under T_points (points leaving the view count as the cap), px; lower is better.
double EdgeAlignmentScore(const CalibrationFrame& f, const Eigen::Matrix4d& T_points, const Eigen::Matrix4d& T,
                          const ExtrinsicCalibrationOptions& o);
// mi's score of one frame under T (nats; 0 with fewer than 50 points in view).
double MutualInformationScore(const CalibrationFrame& f, const Eigen::Matrix4d& camera_from_lidar,
                              const ExtrinsicCalibrationOptions& o);

// Rotation angle (deg) and translation distance (m) between two rigid 4x4 transforms.
double RotationErrorDeg(const Eigen::Matrix4d& a, const Eigen::Matrix4d& b);
double TranslationErrorM(const Eigen::Matrix4d& a, const Eigen::Matrix4d& b);
// PJLab's perturbation: T * dT with dT = [Rz(yaw) Ry(pitch) Rx(roll) | (x, y, z)], degrees and metres.
Eigen::Matrix4d PerturbExtrinsic(const Eigen::Matrix4d& T, double roll_deg, double pitch_deg, double yaw_deg,
                                 double x_m = 0, double y_m = 0, double z_m = 0);

// Pictures: the laser points projected with T coloured by range (near red .. far blue) over the grey image;
// and the matched edge features (laser edge points green, their nearest image edge red, a line between).
cv::Mat DrawProjection(const CalibrationFrame& f, const Eigen::Matrix4d& camera_from_lidar);
cv::Mat DrawMatches(const CalibrationFrame& f, const CalibrationFrameResult& r);
// RGB-D: the image edges (grey) and the depth edge points projected with T and the focal scale (green).
cv::Mat DrawEdgeAlignment(const CalibrationFrame& f, const Eigen::Matrix4d& T, double focal_scale = 1);

}  // namespace recon
