#include "pipeline/features/detector.h"

#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "pipeline/core/error.h"

namespace recon {

const char* ToString(DetectorType t) {
  switch (t) {
    case DetectorType::kSurf:
      return "surf";
    case DetectorType::kOrb:
      return "orb";
    case DetectorType::kSift:
      return "sift";
    case DetectorType::kAkaze:
      return "akaze";
  }
  return "unknown";
}

void DetectorOptions::Check() const {
  if (max_keypoints < 0)
    throw ConfigError("must be >= 0 (0 = no cap), got " + std::to_string(max_keypoints), "max_keypoints");
  if (grid_cols < 0 || grid_rows < 0 || ((grid_cols > 1 || grid_rows > 1) && (grid_cols < 1 || grid_rows < 1)))
    throw ConfigError("bucketing grid must be 0x0 (off) or both >= 1, got " + std::to_string(grid_cols) + " x " +
                          std::to_string(grid_rows),
                      "grid_cols");
  SurfOptions s = surf;
  s.max_keypoints = max_keypoints;
  s.grid_cols = grid_cols;
  s.grid_rows = grid_rows;
  s.Check();
  if (!(orb.scale_factor > 1.f))
    throw ConfigError("must be > 1, got " + std::to_string(orb.scale_factor), "orb.scale_factor");
  if (orb.levels < 1) throw ConfigError("must be >= 1, got " + std::to_string(orb.levels), "orb.levels");
  if (orb.edge_threshold < 0)
    throw ConfigError("must be >= 0, got " + std::to_string(orb.edge_threshold), "orb.edge_threshold");
  if (orb.fast_threshold < 0 || orb.fast_threshold > 255)
    throw ConfigError("must be in [0, 255], got " + std::to_string(orb.fast_threshold), "orb.fast_threshold");
  if (orb.patch_size < 2) throw ConfigError("must be >= 2, got " + std::to_string(orb.patch_size), "orb.patch_size");
  if (sift.octave_layers < 1)
    throw ConfigError("must be >= 1, got " + std::to_string(sift.octave_layers), "sift.octave_layers");
  if (!(sift.contrast_threshold >= 0.0))
    throw ConfigError("must be >= 0, got " + std::to_string(sift.contrast_threshold), "sift.contrast_threshold");
  if (!(sift.edge_threshold > 0.0))
    throw ConfigError("must be > 0, got " + std::to_string(sift.edge_threshold), "sift.edge_threshold");
  if (!(sift.sigma > 0.0)) throw ConfigError("must be > 0, got " + std::to_string(sift.sigma), "sift.sigma");
  if (!(akaze.threshold > 0.f))
    throw ConfigError("must be > 0, got " + std::to_string(akaze.threshold), "akaze.threshold");
  if (akaze.octaves < 1) throw ConfigError("must be >= 1, got " + std::to_string(akaze.octaves), "akaze.octaves");
  if (akaze.octave_layers < 1)
    throw ConfigError("must be >= 1, got " + std::to_string(akaze.octave_layers), "akaze.octave_layers");
}

namespace {

cv::Mat ToGray(const cv::Mat& image) {
  if (image.type() == CV_8UC1) return image;
  cv::Mat gray;
  if (image.type() == CV_8UC3)
    cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
  else if (image.type() == CV_8UC4)
    cv::cvtColor(image, gray, cv::COLOR_BGRA2GRAY);
  else
    throw InputError("image", "feature detection expects an 8-bit grey, BGR or BGRA image, got OpenCV type " +
                                  std::to_string(image.type()));
  return gray;
}

FeatureSet FromOpenCv(const std::vector<cv::KeyPoint>& cv_kps, const cv::Mat& desc, const cv::Mat& gray,
                      const DetectorOptions& opts, DescriptorKind kind, int dim, int cv_type) {
  FeatureSet fs;
  fs.kind = kind;
  fs.detector = ToString(opts.type);
  std::vector<Keypoint> kps;
  kps.reserve(cv_kps.size());
  for (const cv::KeyPoint& k : cv_kps) {
    Keypoint kp;
    kp.x = k.pt.x;
    kp.y = k.pt.y;
    kp.size = k.size;
    kp.angle_deg = k.angle < 0.f ? -1.f : (k.angle >= 360.f ? k.angle - 360.f : k.angle);
    kp.response = k.response;
    kp.octave = opts.type == DetectorType::kSift ? static_cast<int16_t>(static_cast<int8_t>(k.octave & 255))
                                                 : static_cast<int16_t>(k.octave);
    kp.laplacian_sign = 0;
    kps.push_back(kp);
  }
  const std::vector<int> keep =
      SelectKeypoints(kps, gray.cols, gray.rows, opts.max_keypoints, opts.grid_cols, opts.grid_rows, opts.grid_fill);
  if (!desc.empty()) {
    RECON_CHECK(desc.rows == static_cast<int>(cv_kps.size()));
    RECON_CHECK(desc.type() == cv_type);
    dim = desc.cols;
  }
  fs.descriptors = cv::Mat(static_cast<int>(keep.size()), dim, cv_type);
  fs.keypoints.reserve(keep.size());
  for (size_t i = 0; i < keep.size(); ++i) {
    fs.keypoints.push_back(kps[keep[i]]);
    desc.row(keep[i]).copyTo(fs.descriptors.row(static_cast<int>(i)));
  }
  return fs;
}

}  // namespace

FeatureSet DetectFeatures(const cv::Mat& image, const DetectorOptions& opts) {
  opts.Check();
  if (opts.type == DetectorType::kSurf) {
    SurfOptions s = opts.surf;
    s.max_keypoints = opts.max_keypoints;
    s.grid_cols = opts.grid_cols;
    s.grid_rows = opts.grid_rows;
    s.grid_fill = opts.grid_fill;
    return DetectSurf(image, s);
  }
  FeatureSet empty;
  empty.detector = ToString(opts.type);
  const bool binary = opts.type == DetectorType::kOrb || opts.type == DetectorType::kAkaze;
  empty.kind = binary ? DescriptorKind::kBinary : DescriptorKind::kFloat32;
  const int dim = opts.type == DetectorType::kOrb ? 32 : (opts.type == DetectorType::kAkaze ? 61 : 128);
  const int cv_type = binary ? CV_8U : CV_32F;
  empty.descriptors = cv::Mat(0, dim, cv_type);
  if (image.empty()) return empty;
  const cv::Mat gray = ToGray(image);
  const bool bucketing = opts.grid_cols * opts.grid_rows > 1;
  // With bucketing the detector must over-detect so the cells have candidates to choose from.
  const int want = opts.max_keypoints == 0 ? 0 : (bucketing ? 4 * opts.max_keypoints : opts.max_keypoints);

  std::vector<cv::KeyPoint> kps;
  cv::Mat desc;
  if (opts.type == DetectorType::kOrb) {
    cv::Ptr<cv::ORB> orb =
        cv::ORB::create(want == 0 ? 100000 : want, opts.orb.scale_factor, opts.orb.levels, opts.orb.edge_threshold, 0,
                        2, cv::ORB::HARRIS_SCORE, opts.orb.patch_size, opts.orb.fast_threshold);
    orb->detectAndCompute(gray, cv::noArray(), kps, desc);
  } else if (opts.type == DetectorType::kSift) {
    cv::Ptr<cv::SIFT> sift = cv::SIFT::create(want, opts.sift.octave_layers, opts.sift.contrast_threshold,
                                              opts.sift.edge_threshold, opts.sift.sigma);
    sift->detectAndCompute(gray, cv::noArray(), kps, desc);
  } else {
    cv::Ptr<cv::AKAZE> akaze = cv::AKAZE::create(cv::AKAZE::DESCRIPTOR_MLDB, 0, 3, opts.akaze.threshold,
                                                 opts.akaze.octaves, opts.akaze.octave_layers, cv::KAZE::DIFF_PM_G2);
    akaze->detectAndCompute(gray, cv::noArray(), kps, desc);
  }
  if (kps.empty()) return empty;
  return FromOpenCv(kps, desc, gray, opts, empty.kind, dim, cv_type);
}

}  // namespace recon
