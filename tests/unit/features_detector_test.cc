// DetectFeatures (pipeline/features/detector.h) for every detector type, and AttachDepth
// (pipeline/features/feature_set.h) on hand-made depth images.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <string>
#include <vector>

#include "pipeline/core/error.h"
#include "pipeline/features/detector.h"

namespace recon {
namespace {

namespace fs = std::filesystem;

cv::Mat TestImage() {
  const fs::path dir = fs::path(RECON_SHARED_DATA) / "tum_fr1_desk_9frames" / "rgb";
  if (fs::is_directory(dir)) {
    std::vector<std::string> files;
    for (const auto& e : fs::directory_iterator(dir)) files.push_back(e.path().string());
    std::sort(files.begin(), files.end());
    if (!files.empty()) return cv::imread(files[0], cv::IMREAD_COLOR);
  }
  // Synthetic fallback: smoothed random texture, so the tests still run without the data.
  std::mt19937_64 rng(21);
  std::uniform_int_distribution<int> u(0, 255);
  cv::Mat noise(61, 81, CV_8UC3);
  for (int y = 0; y < noise.rows; ++y)
    for (int x = 0; x < noise.cols; ++x) noise.at<cv::Vec3b>(y, x) = cv::Vec3b(u(rng), u(rng), u(rng));
  cv::Mat img;
  cv::resize(noise, img, cv::Size(640, 480), 0, 0, cv::INTER_CUBIC);
  return img;
}

struct Expect {
  DetectorType type;
  DescriptorKind kind;
  int cv_type;
  int dim;
};

const std::vector<Expect> kTypes = {{DetectorType::kSurf, DescriptorKind::kFloat32, CV_32F, 64},
                                    {DetectorType::kSift, DescriptorKind::kFloat32, CV_32F, 128},
                                    {DetectorType::kOrb, DescriptorKind::kBinary, CV_8U, 32},
                                    {DetectorType::kAkaze, DescriptorKind::kBinary, CV_8U, 61}};

TEST(DetectFeatures, EveryTypeReturnsItsKindCappedAndSorted) {
  const cv::Mat img = TestImage();
  ASSERT_FALSE(img.empty());
  for (const Expect& e : kTypes) {
    DetectorOptions o;
    o.type = e.type;
    o.max_keypoints = 300;
    const FeatureSet f = DetectFeatures(img, o);
    SCOPED_TRACE(ToString(e.type));
    EXPECT_EQ(f.detector, ToString(e.type));
    EXPECT_EQ(f.kind, e.kind);
    EXPECT_EQ(f.descriptors.type(), e.cv_type);
    EXPECT_EQ(f.descriptors.cols, e.dim);
    EXPECT_EQ(f.descriptors.rows, static_cast<int>(f.size()));
    EXPECT_TRUE(f.descriptors.isContinuous());
    EXPECT_GT(f.size(), 100u);
    EXPECT_LE(f.size(), 300u);
    for (size_t i = 1; i < f.size(); ++i) EXPECT_GE(f.keypoints[i - 1].response, f.keypoints[i].response);
    for (const Keypoint& k : f.keypoints) {
      EXPECT_TRUE(k.x >= 0.f && k.x < img.cols && k.y >= 0.f && k.y < img.rows);
      EXPECT_GT(k.size, 0.f);
      EXPECT_TRUE(k.angle_deg == -1.f || (k.angle_deg >= 0.f && k.angle_deg < 360.f)) << k.angle_deg;
      if (e.type != DetectorType::kSurf) {
        EXPECT_EQ(k.laplacian_sign, 0);
      }
    }
    EXPECT_FALSE(f.has_depth());
  }
}

TEST(DetectFeatures, GreyAndColourInputAgree) {
  const cv::Mat img = TestImage();
  cv::Mat gray;
  cv::cvtColor(img, gray, cv::COLOR_BGR2GRAY);
  for (const Expect& e : kTypes) {
    DetectorOptions o;
    o.type = e.type;
    o.max_keypoints = 200;
    const FeatureSet a = DetectFeatures(img, o), b = DetectFeatures(gray, o);
    ASSERT_EQ(a.size(), b.size()) << ToString(e.type);
    EXPECT_EQ(cv::norm(a.descriptors, b.descriptors, cv::NORM_INF), 0.0) << ToString(e.type);
  }
}

TEST(DetectFeatures, BlackFlatAndEmptyImagesGiveNoKeypoints) {
  for (const Expect& e : kTypes) {
    DetectorOptions o;
    o.type = e.type;
    for (const cv::Mat& img :
         {cv::Mat(480, 640, CV_8UC3, cv::Scalar(0, 0, 0)), cv::Mat(480, 640, CV_8UC1, cv::Scalar(77)), cv::Mat()}) {
      FeatureSet f;
      ASSERT_NO_THROW(f = DetectFeatures(img, o)) << ToString(e.type);
      EXPECT_EQ(f.size(), 0u) << ToString(e.type);
      EXPECT_EQ(f.descriptors.rows, 0) << ToString(e.type);
      EXPECT_EQ(f.descriptors.cols, e.dim) << ToString(e.type);
      EXPECT_EQ(f.descriptors.type(), e.cv_type) << ToString(e.type);
      EXPECT_EQ(f.kind, e.kind) << ToString(e.type);
    }
  }
}

TEST(DetectFeatures, BucketingAppliesToOpenCvTypes) {
  const cv::Mat img = TestImage();
  DetectorOptions o;
  o.type = DetectorType::kOrb;
  o.max_keypoints = 160;
  o.grid_cols = 4;
  o.grid_rows = 4;
  o.grid_fill = false;
  const FeatureSet f = DetectFeatures(img, o);
  std::vector<int> cells(16, 0);
  for (const Keypoint& k : f.keypoints)
    cells[std::min(3, int(k.y * 4 / img.rows)) * 4 + std::min(3, int(k.x * 4 / img.cols))]++;
  for (int c : cells) EXPECT_LE(c, 10);
  EXPECT_LE(f.size(), 160u);
  EXPECT_GT(f.size(), 80u);
}

TEST(DetectFeatures, SurfThroughDetectorUsesDetectorCap) {
  DetectorOptions o;
  o.max_keypoints = 50;
  o.surf.max_keypoints = 5000;  // replaced by the detector-level cap
  const FeatureSet f = DetectFeatures(TestImage(), o);
  EXPECT_EQ(f.size(), 50u);
}

TEST(DetectFeatures, OptionErrorsNameTheKey) {
  DetectorOptions o;
  o.max_keypoints = -1;
  EXPECT_THROW(o.Check(), ConfigError);
  o = DetectorOptions();
  o.surf.intervals = 2;
  try {
    o.Check();
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "surf.intervals");
  }
  o = DetectorOptions();
  o.orb.scale_factor = 1.0f;
  EXPECT_THROW(o.Check(), ConfigError);
  EXPECT_THROW(DetectFeatures(cv::Mat(20, 20, CV_32FC1, cv::Scalar(0.5)), DetectorOptions()), InputError);
}

TEST(DetectFeatures, InputImageIsNotModified) {
  const cv::Mat img = TestImage();
  cv::Mat gray;
  cv::cvtColor(img, gray, cv::COLOR_BGR2GRAY);
  const cv::Mat copy = gray.clone();
  for (const Expect& e : kTypes) {
    DetectorOptions o;
    o.type = e.type;
    DetectFeatures(gray, o);
    EXPECT_EQ(cv::norm(gray, copy, cv::NORM_INF), 0.0) << ToString(e.type);
  }
}

TEST(DetectFeatures, OpenCvTypesAreRepeatable) {
  const cv::Mat img = TestImage();
  for (DetectorType t : {DetectorType::kOrb, DetectorType::kSift, DetectorType::kAkaze}) {
    DetectorOptions o;
    o.type = t;
    const FeatureSet a = DetectFeatures(img, o), b = DetectFeatures(img, o);
    ASSERT_EQ(a.size(), b.size()) << ToString(t);
    EXPECT_EQ(cv::norm(a.descriptors, b.descriptors, cv::NORM_INF), 0.0) << ToString(t);
  }
}

// --- AttachDepth -----------------------------------------------------------------------------

FeatureSet At(std::vector<std::pair<float, float>> xy) {
  FeatureSet f;
  for (auto [x, y] : xy) {
    Keypoint k;
    k.x = x;
    k.y = y;
    f.keypoints.push_back(k);
  }
  f.descriptors = cv::Mat(static_cast<int>(xy.size()), 64, CV_32F, cv::Scalar(0));
  return f;
}

TEST(AttachDepth, NearestValidDepthInWindow) {
  Intrinsics K;
  K.width = 40;
  K.height = 30;
  K.fx = 100.0;
  K.fy = 110.0;
  K.cx = 20.0;
  K.cy = 15.0;
  cv::Mat depth(30, 40, CV_32FC1, cv::Scalar(0.f));
  depth.at<float>(10, 10) = 2.0f;                                    // exact hit
  depth.at<float>(20, 31) = 1.5f;                                    // 1 px right of (30, 20)
  depth.at<float>(20, 28) = 9.0f;                                    // 2 px left: farther
  depth.at<float>(5, 30) = std::numeric_limits<float>::quiet_NaN();  // NaN is invalid
  depth.at<float>(5, 31) = -1.f;                                     // negative is invalid
  depth.at<float>(4, 29) = 3.0f;                                     // diagonal, distance sqrt 2
  depth.at<float>(25, 5) = 4.0f, depth.at<float>(27, 7) = 5.0f;      // ties: dy smaller first
  FeatureSet f =
      At({{10.2f, 9.8f}, {30.4f, 20.1f}, {30.0f, 5.0f}, {2.0f, 2.0f}, {6.0f, 26.0f}, {39.6f, 29.6f}, {-3.f, 4.f}});
  AttachDepth(depth, K, 2, &f);
  ASSERT_TRUE(f.has_depth());
  EXPECT_FLOAT_EQ(f.depth_m[0], 2.0f);
  EXPECT_FLOAT_EQ(f.depth_m[1], 1.5f);
  EXPECT_FLOAT_EQ(f.depth_m[2], 3.0f);
  EXPECT_FLOAT_EQ(f.depth_m[3], 0.f);   // nothing within 2 px
  EXPECT_FLOAT_EQ(f.depth_m[4], 4.0f);  // (5, 25) and (7, 27) both at distance sqrt 2: dy -1 first
  EXPECT_FLOAT_EQ(f.depth_m[5], 0.f);
  EXPECT_FLOAT_EQ(f.depth_m[6], 0.f);  // outside the image
  EXPECT_TRUE(f.HasDepth(0));
  EXPECT_FALSE(f.HasDepth(3));
  // The point back-projects the keypoint's own sub-pixel position at the found depth.
  const Eigen::Vector3f p = f.points_cam[1];
  EXPECT_NEAR(p.z(), 1.5f, 1e-6);
  EXPECT_NEAR(p.x(), (30.4 - 20.0) / 100.0 * 1.5, 1e-5);
  EXPECT_NEAR(p.y(), (20.1 - 15.0) / 110.0 * 1.5, 1e-5);
  EXPECT_EQ(f.points_cam[3], Eigen::Vector3f::Zero());
  // Radius 0: exact pixel only.
  AttachDepth(depth, K, 0, &f);
  EXPECT_FLOAT_EQ(f.depth_m[0], 2.0f);
  EXPECT_FLOAT_EQ(f.depth_m[1], 0.f);
}

TEST(AttachDepth, ErrorsAndEmptyDepth) {
  Intrinsics K;
  FeatureSet f = At({{1.f, 1.f}});
  EXPECT_THROW(AttachDepth(cv::Mat(10, 10, CV_16UC1, cv::Scalar(1000)), K, 1, &f), InputError);
  EXPECT_THROW(AttachDepth(cv::Mat(10, 10, CV_32FC1, cv::Scalar(1.f)), K, -1, &f), ConfigError);
  AttachDepth(cv::Mat(), K, 1, &f);
  ASSERT_TRUE(f.has_depth());
  EXPECT_FALSE(f.HasDepth(0));
}

TEST(AttachDepth, RealFrameMostKeypointsGetDepth) {
  const fs::path root = fs::path(RECON_SHARED_DATA) / "tum_fr1_desk_9frames";
  if (!fs::is_directory(root)) GTEST_SKIP() << "SKIPPED: ../shared/data not found";
  std::ifstream assoc((root / "associations.txt").string());
  std::string ts_rgb, rgb, ts_d, dep;
  ASSERT_TRUE(static_cast<bool>(assoc >> ts_rgb >> rgb >> ts_d >> dep));
  const cv::Mat color = cv::imread((root / rgb).string(), cv::IMREAD_COLOR);
  const cv::Mat raw = cv::imread((root / dep).string(), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(raw.type(), CV_16UC1);
  cv::Mat depth;
  raw.convertTo(depth, CV_32F, 1.0 / 5000.0);
  Intrinsics K;
  K.fx = 517.3, K.fy = 516.5, K.cx = 318.6, K.cy = 255.3;
  FeatureSet f = DetectFeatures(color, DetectorOptions());
  AttachDepth(depth, K, 2, &f);
  size_t with = 0;
  for (size_t i = 0; i < f.size(); ++i)
    if (f.HasDepth(i)) {
      ++with;
      EXPECT_GT(f.depth_m[i], 0.3f);
      EXPECT_LT(f.depth_m[i], 6.0f);
      EXPECT_FLOAT_EQ(f.points_cam[i].z(), f.depth_m[i]);
    }
  EXPECT_GT(with, f.size() * 6 / 10);
}

}  // namespace
}  // namespace recon
