// SURF: Speeded-Up Robust Features (Bay, Tuytelaars, Van Gool, ECCV 2006; Bay, Ess, Tuytelaars,
// Van Gool, CVIU 110(3) 2008), implemented here from the method (Debian's OpenCV has no
// xfeatures2d).
//
// Pipeline:
//  1. Grey image (0..255) -> int32 integral image.
//  2. Fast-Hessian: box-filter approximations Dxx, Dyy (lobes l = L / 3 wide, 2 l - 1 long) and Dxy
//     (four l x l squares one pixel apart) of side L, each normalised by L^2;
//     det = Dxx Dyy - (0.9 Dxy)^2. Two scale spaces:
//     - paper (SurfOptions::Paper(), pyramid = false): the filters grow on the one integral image,
//       L = 3 (2^(o+1) (i+1) + 1) for octave o, interval i (9, 15, 21, 27 | 15, 27, 39, 51 | ...),
//       sampled every initial_step * 2^o px (a layer equal to one of the previous octave is
//       subsampled from it).
//     - pyramid (default): levels j = 0, 1, ... of the image reduced by 2^(-j / levels_per_octave)
//       (cv::resize, then cv::pyrDown from level j - levels_per_octave), each Gaussian-blurred to
//       pre_blur_sigma of its own pixels, with its own integral image; on every level L = 9, 15, 21
//       (levels_per_octave > 1) or 9, 15, 21, 27 (= 1) sampled every initial_step level px.
//       Why: with box filters alone the detector is far less repeatable under rotation than SIFT
//       (features_homography: 38-46 % vs 73 % at 15-45 degrees with the paper scale space), because
//       large box filters are anisotropic (diagonal edges fire) and the 2 px grid aliases; small
//       filters on blurred, densely sampled levels keep the box filters but fix both (75-85 %).
//     Border (mirror_border, default): the box filters read the image mirrored beyond its border
//     (reflect-101, as SIFT's Gaussian filtering), so maxima are searched up to border_margin level
//     px from it. Without it (the paper setting) a maximum needs the largest filter of its octave
//     inside the image: 11 level px on the pyramid, i.e. 22 input px at level 3 and 88 at level 9.
//     Why: under a 2x zoom the keypoints of A near the edge of the common region lie next to B's
//     border at twice their scale; B could not detect them (features_homography scale 2
//     repeatability 69.8 -> 80.0 %, SIFT 76.6 %).
//     On the pyramid only the middle layer (L = 15) is computed on the whole grid; L = 9 and 21 are
//     evaluated at the 3 x 3 neighbourhoods of the samples that pass its in-layer pre-test.
//  3. Candidates: det > hessian_threshold and greater than its 26 neighbours in the 3 x 3 x 3
//     (x, y, layer) neighbourhood, inner layers only (an exact tie is won by the later sample);
//     optionally edge-like maxima rejected as in SIFT (trace^2 / det > (r + 1)^2 / r, r = edge_ratio).
//  4. Interpolation: quadratic fit of det in (x, y, L) (Brown & Lowe 2002), rejected when the
//     offset exceeds max_interp_offset samples in any dimension (optional re-centring).
//  5. Selection: strongest max_keypoints by response; optionally grid bucketing first.
//  6. Orientation (unless upright): responses (see "Responses" below; the paper: Haar wavelets of
//     side ~4 s) at the samples of step s within radius 6 s, Gaussian weights sigma 2 s, binned by
//     angle (5 degrees); the 60-degree window (sliding in 5-degree steps) with the longest summed
//     response vector gives the angle.
//  7. Descriptor: 20 s window rotated to the orientation, 4 x 4 sub-regions of 5 x 5 samples
//     (step s), responses as below (paper: Haar side ~2 s), Gaussian sigma 3.3 s about the
//     keypoint, sums (dx, dy, |dx|, |dy|) of the rotated responses per sub-region -> 64 floats
//     (extended: dx, |dx| split by the sign of dy and dy, |dy| by the sign of dx -> 128), unit L2
//     norm. msurf: Agrawal et al.'s M-SURF window instead: 24 s, 4 x 4 sub-regions of 9 x 9
//     samples overlapping by 2 s, each weighted by a Gaussian sigma 2.5 s about its own centre, the
//     sub-region vectors by a Gaussian sigma 1.5 (sub-region units) about the keypoint.
//     Responses (gradients_from_levels, default on the pyramid): instead of the Haar wavelets on the
//     input image at positions rounded to pixels, the central-difference gradient of the keypoint's
//     own blurred level (sigma pre_blur_sigma ~ 0.85 s level px), bilinear at the exact (rotated)
//     sample positions, for orientation and descriptor alike. Why: the 4 s Haar takes differences
//     over 4 s, where the image is not linear, so its direction is pulled towards the axes (on real
//     frames rotated by 30 degrees: an error of -3 sin(4 phi) degrees plus scatter, 45 % of repeated
//     keypoints within 5 degrees against 75 % from the level's gradient); the smoothing the Haar
//     boxes gave comes from the level's Gaussian instead (features_homography matching score under
//     15-60 degrees rotation 37-53 % -> 60-71 %, SIFT 62-67 %). Without the pyramid, and with
//     gradients_from_levels = false, the paper's Haar wavelets (side ~4 s orientation, ~2 s
//     descriptor) on the input image are used.
//     Samples whose Haar box leaves the image, or outside the level, contribute zero.
// Scale: s = 1.2 L / 9 in the pixels of the level the keypoint was found on, times the level's
// reduction (pyramid) -> input pixels; Keypoint::size = 2 s (see feature_set.h). A Gaussian blob of
// standard deviation sigma (px) is detected at its centre (within 0.1 px) with s = 0.88 .. 0.92 sigma
// with the defaults and 0.69 .. 0.78 sigma in the paper scale space (measured for sigma 2.5 .. 16;
// the pre-blur adds to the filters' own scale; features_surf_test checks both). The smallest detectable s is 2.0 (L =
// 15 on level 0). Keypoint::octave: paper: octave o; pyramid: level j (octave = j / levels_per_octave).
//
// Determinism: output is a pure function of the image and options, bit-identical for any
// `threads` value (OpenMP only over keypoints, each writing its own descriptor row).
// Thread safety: DetectSurf may be called concurrently from several threads (per-thread buffers).
// The input image is never modified.
#pragma once

#include <opencv2/core.hpp>

#include "pipeline/features/feature_set.h"

namespace recon {

struct SurfOptions {
  // Scale space (see above). Defaults: tuned pyramid; SurfOptions::Paper() gives the paper's.
  bool pyramid = true;          // image pyramid with small box filters (false: growing filters)
  int levels_per_octave = 3;    // pyramid levels per octave, 1..4 (1: sides 9..27; > 1: 9, 15, 21)
  double pre_blur_sigma = 1.7;  // Gaussian sigma of every pyramid level, level px (0 = none)
  int octaves = 4;              // octaves, >= 1 (pyramid: stops earlier when a level is too small)
  int intervals = 4;            // paper scale space: filter sizes per octave, >= 3
  int initial_step = 1;         // sampling step, px: pyramid: on every level; paper: octave 0
                                //   (doubling per octave; the paper uses 2)
  // Detection.
  double hessian_threshold = 0.5;       // min det(H) response (0..255 intensities, area-normalised
                                        //   filters; the blur lowers responses, so the paper's scale
                                        //   needs ~8 for a similar count); TUM fr1 rpy frames give ~780-1430
  double max_interp_offset = 1.0;       // reject when the quadratic fit moves > this many samples
                                        //   (paper / OpenSURF 0.5; OpenCV 1)
  int refine_iterations = 0;            // re-centre on the neighbour and refit when the fit leaves the
                                        //   sample (Lowe), 0..10; 0 = off
  double edge_ratio = 8.0;              // reject edge-like maxima: trace^2 / det > (r + 1)^2 / r; 0 = off
                                        //   (the paper has none; box filters respond to diagonal edges)
  bool mirror_border = true;            // box filters read the image mirrored beyond its border
                                        //   (reflect-101, as SIFT's Gaussians), so maxima are searched up
                                        //   to border_margin px from it; false: only where the largest
                                        //   filter of the octave fits inside the image
  int border_margin = 5;                // min distance of a maximum from the border, level px (SIFT: 5)
  bool scale_dependent_weight = false;  // Dxy weight 0.9 at L = 9 scaled by the filters' moment
                                        //   ratio at L (the paper keeps 0.9 for all L)
  // Description.
  bool upright = false;               // U-SURF: no orientation (angle_deg = -1), upright descriptor
  bool gradients_from_levels = true;  // pyramid: orientation and descriptor from the gradient of
                                      //   the keypoint's blurred level, bilinear at the exact sample
                                      //   positions; false: the paper's Haar wavelets on the input
  bool extended = false;              // 128-float descriptor instead of 64
  bool msurf = false;                 // M-SURF window (Agrawal et al. 2008): 24 s, overlapping 9 s
                                      //   sub-regions, two Gaussian weightings; false: the paper's 20 s
                                      //   (features_homography with gradients_from_levels: matching
                                      //   score -3..-4 under rotation, -9 at scale 0.5, +2..+7 under blur)
  // Selection.
  int max_keypoints = 1500;  // keep the strongest N by response; 0 = no cap
  int grid_cols = 0;         // bucketing grid (0 or 1 with grid_rows 0 or 1 = off): each cell
  int grid_rows = 0;         //   keeps its strongest max_keypoints / cells first ...
  bool grid_fill = true;     //   ... then the remaining slots go to the strongest leftovers
  int threads = 1;           // OpenMP threads for orientation/descriptors (results identical)

  // The method as published: growing box filters, 4 octaves x 4 intervals, step 2, offset 0.5,
  // no blur, no edge test, threshold 8 (same keypoint count range on TUM frames).
  static SurfOptions Paper();
  // Throws ConfigError("...", "surf.<key>") naming the violated constraint and the value.
  void Check() const;
};

// Detects SURF keypoints and computes their descriptors. image: CV_8UC1 grey, CV_8UC3 BGR or
// CV_8UC4 BGRA (converted with cv::cvtColor); empty, flat or black images give zero keypoints.
// Returns kind kFloat32, descriptors N x 64 (or 128) CV_32F, keypoints sorted by response.
// Throws InputError on another image type, ConfigError on bad options.
FeatureSet DetectSurf(const cv::Mat& image, const SurfOptions& opts = {});

// Selection step shared by all detectors: indices of the keypoints to keep, in decreasing response
// (ties: smaller y, then smaller x, then lower index). max_keypoints 0 = all. Bucketing as in
// SurfOptions (grid over width x height); grid_cols * grid_rows <= 1 disables it.
std::vector<int> SelectKeypoints(const std::vector<Keypoint>& kps, int width, int height, int max_keypoints,
                                 int grid_cols, int grid_rows, bool grid_fill);

// Test seam: the orientation (degrees) of each (x, y, s) (level pixels) from the central-difference
// gradient of the CV_8UC1 image `level`, by the scalar code (simd false) or the AVX2 code that
// DetectSurf uses when built for it (simd true; the scalar result when it is not).
std::vector<float> SurfOrientationsForTest(const cv::Mat& level, const std::vector<cv::Vec3f>& at, bool simd);
// The 64-value descriptors DetectSurf computes on such a level at (x, y, s, angle in degrees).
cv::Mat SurfDescriptorsForTest(const cv::Mat& level, const std::vector<cv::Vec4f>& at);

}  // namespace recon
