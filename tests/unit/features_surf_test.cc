// Our SURF (pipeline/features/surf.h) on synthetic images with known answers and on real TUM frames.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <string>
#include <vector>

#include "pipeline/core/error.h"
#include "pipeline/features/surf.h"

namespace recon {
namespace {

namespace fs = std::filesystem;

// A Gaussian blob of standard deviation sigma_px and signed amplitude on a grey background.
cv::Mat Blob(int size, double cx, double cy, double sigma_px, double amplitude) {
  cv::Mat img(size, size, CV_8UC1);
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x) {
      const double r2 = (x - cx) * (x - cx) + (y - cy) * (y - cy);
      img.at<uint8_t>(y, x) = cv::saturate_cast<uint8_t>(128.0 + amplitude * std::exp(-r2 / (2 * sigma_px * sigma_px)));
    }
  return img;
}

// Smoothed random texture (a real-looking, corner-rich synthetic image), seeded.
cv::Mat Texture(int width, int height, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<int> u(0, 255);
  cv::Mat noise(height / 8 + 1, width / 8 + 1, CV_8UC1);
  for (int y = 0; y < noise.rows; ++y)
    for (int x = 0; x < noise.cols; ++x) noise.at<uint8_t>(y, x) = static_cast<uint8_t>(u(rng));
  cv::Mat big;
  cv::resize(noise, big, cv::Size(width, height), 0, 0, cv::INTER_CUBIC);
  cv::GaussianBlur(big, big, cv::Size(0, 0), 1.0);
  return big;
}

std::string DeskFrame(int index) {
  const fs::path dir = fs::path(RECON_SHARED_DATA) / "tum_fr1_desk_9frames" / "rgb";
  if (!fs::is_directory(dir)) return "";
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().extension() == ".png") files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  if (index >= static_cast<int>(files.size())) return "";
  return files[index];
}

const Keypoint* Nearest(const FeatureSet& f, float x, float y, float max_dist_px, int* index = nullptr) {
  const Keypoint* best = nullptr;
  float best_d2 = max_dist_px * max_dist_px;
  for (size_t i = 0; i < f.keypoints.size(); ++i) {
    const Keypoint& k = f.keypoints[i];
    const float d2 = (k.x - x) * (k.x - x) + (k.y - y) * (k.y - y);
    if (d2 <= best_d2) {
      best_d2 = d2;
      best = &k;
      if (index) *index = static_cast<int>(i);
    }
  }
  return best;
}

float DescriptorDistance(const cv::Mat& a, int ia, const cv::Mat& b, int ib) {
  return static_cast<float>(cv::norm(a.row(ia), b.row(ib), cv::NORM_L2));
}

// Documented in surf.h: s = size / 2 is 0.88 .. 0.92 sigma (defaults) or 0.69 .. 0.78 sigma (paper).
void CheckBlobScale(const SurfOptions& base, double min_ratio, double max_ratio) {
  std::vector<double> scales;
  for (double sigma : {3.0, 6.0, 12.0}) {
    const double cx = 128.3, cy = 127.6;
    SurfOptions o = base;
    o.hessian_threshold = 0.5;
    o.max_keypoints = 0;
    const FeatureSet f = DetectSurf(Blob(256, cx, cy, sigma, -100.0), o);
    ASSERT_FALSE(f.empty()) << "sigma " << sigma;
    const Keypoint& k = f.keypoints[0];  // strongest
    EXPECT_NEAR(k.x, cx, 0.25) << "sigma " << sigma;
    EXPECT_NEAR(k.y, cy, 0.25) << "sigma " << sigma;
    const double s = k.size / 2.0;  // documented: size = 2 s
    EXPECT_GE(s / sigma, min_ratio) << "sigma " << sigma << " s " << s;
    EXPECT_LE(s / sigma, max_ratio) << "sigma " << sigma << " s " << s;
    scales.push_back(s);
    EXPECT_EQ(f.descriptors.rows, static_cast<int>(f.size()));
    EXPECT_EQ(f.descriptors.cols, 64);
  }
  // Proportional: doubling the blob doubles the scale (within 15 %).
  EXPECT_NEAR(scales[1] / scales[0], 2.0, 0.3);
  EXPECT_NEAR(scales[2] / scales[1], 2.0, 0.3);
}

TEST(Surf, GaussianBlobScaleDefaults) { CheckBlobScale(SurfOptions(), 0.82, 0.98); }
TEST(Surf, GaussianBlobScalePaper) { CheckBlobScale(SurfOptions::Paper(), 0.64, 0.84); }

TEST(Surf, LaplacianSignFlipsWithContrast) {
  for (const SurfOptions& base : {SurfOptions(), SurfOptions::Paper()}) {
    SurfOptions o = base;
    o.hessian_threshold = 0.5;
    o.max_keypoints = 0;
    const FeatureSet dark = DetectSurf(Blob(160, 80.2, 79.7, 5.0, -90.0), o);
    const FeatureSet bright = DetectSurf(Blob(160, 80.2, 79.7, 5.0, +90.0), o);
    ASSERT_FALSE(dark.empty());
    ASSERT_FALSE(bright.empty());
    const Keypoint& kd = dark.keypoints[0];
    const Keypoint& kb = bright.keypoints[0];
    EXPECT_NEAR(kd.x, 80.2, 0.3);
    EXPECT_NEAR(kd.y, 79.7, 0.3);
    EXPECT_EQ(kd.laplacian_sign, +1);  // dark blob: positive trace of the Hessian
    EXPECT_EQ(kb.laplacian_sign, -1);
    EXPECT_NEAR(kd.x, kb.x, 0.05);
    EXPECT_NEAR(kd.size, kb.size, 0.05 * kd.size);
    EXPECT_NEAR(kd.response, kb.response, 0.05 * kd.response);
  }
}

TEST(Surf, FlatAndBlackAndTinyImagesGiveNoKeypoints) {
  for (const cv::Mat& img :
       {cv::Mat(480, 640, CV_8UC1, cv::Scalar(0)), cv::Mat(480, 640, CV_8UC3, cv::Scalar(90, 120, 200)), cv::Mat(),
        cv::Mat(5, 5, CV_8UC1, cv::Scalar(7))}) {
    FeatureSet f;
    ASSERT_NO_THROW(f = DetectSurf(img));
    EXPECT_EQ(f.size(), 0u);
    EXPECT_EQ(f.descriptors.rows, 0);
    EXPECT_EQ(f.descriptors.cols, 64);
    EXPECT_EQ(f.descriptors.type(), CV_32F);
    EXPECT_EQ(f.kind, DescriptorKind::kFloat32);
  }
}

TEST(Surf, RejectsUnsupportedImageTypeAndBadOptions) {
  EXPECT_THROW(DetectSurf(cv::Mat(50, 50, CV_16UC1, cv::Scalar(1))), InputError);
  SurfOptions o;
  o.octaves = 0;
  try {
    o.Check();
    FAIL() << "octaves 0 accepted";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "surf.octaves");
    EXPECT_NE(std::string(e.what()).find("got 0"), std::string::npos) << e.what();
  }
  o = SurfOptions();
  o.hessian_threshold = -1.0;
  EXPECT_THROW(o.Check(), ConfigError);
  o = SurfOptions();
  o.grid_cols = 4;  // rows missing
  EXPECT_THROW(o.Check(), ConfigError);
  o = SurfOptions();
  o.border_margin = -1;
  EXPECT_THROW(o.Check(), ConfigError);
  o = SurfOptions();
  o.threads = 0;
  EXPECT_THROW(DetectSurf(Texture(64, 64, 1), o), ConfigError);
  EXPECT_NO_THROW(SurfOptions().Check());
}

// Rotation by exactly 90 degrees in the paper scale space: with h - 1 divisible by the coarsest
// sampling step (16) the grid maps onto itself and the box filters are 90-degree symmetric, so
// keypoints must reappear at the rotated positions with the same scale, orientation + 90 and nearly
// equal descriptors.
void CheckRotation90Exact(const cv::Mat& gray) {
  ASSERT_EQ((gray.rows - 1) % 16, 0);
  cv::Mat rotated;
  cv::rotate(gray, rotated, cv::ROTATE_90_CLOCKWISE);  // (x, y) -> (h - 1 - y, x)
  SurfOptions o = SurfOptions::Paper();
  o.max_keypoints = 0;
  const FeatureSet a = DetectSurf(gray, o);
  const FeatureSet b = DetectSurf(rotated, o);
  ASSERT_GT(a.size(), 100u);
  int repeated = 0, desc_ok = 0, angle_ok = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    const Keypoint& ka = a.keypoints[i];
    int j = -1;
    const Keypoint* kb = Nearest(b, gray.rows - 1 - ka.y, ka.x, 0.05f, &j);
    if (kb == nullptr || std::abs(kb->size - ka.size) > 1e-3f * ka.size) continue;
    ++repeated;
    EXPECT_EQ(kb->laplacian_sign, ka.laplacian_sign);
    double d_angle = std::fmod(kb->angle_deg - ka.angle_deg - 90.0 + 720.0, 360.0);
    if (d_angle > 180.0) d_angle -= 360.0;
    if (std::abs(d_angle) < 2.0) ++angle_ok;
    if (DescriptorDistance(a.descriptors, static_cast<int>(i), b.descriptors, j) < 0.15f) ++desc_ok;
  }
  const double n = static_cast<double>(a.size());
  EXPECT_GE(repeated / n, 0.97) << repeated << " of " << a.size();
  EXPECT_GE(desc_ok / std::max(1.0, double(repeated)), 0.9) << desc_ok << " of " << repeated;
  EXPECT_GE(angle_ok / std::max(1.0, double(repeated)), 0.9) << angle_ok << " of " << repeated;
}

TEST(Surf, Rotation90ExactPaperSyntheticTexture) { CheckRotation90Exact(Texture(481, 465, 7)); }

TEST(Surf, Rotation90ExactPaperRealFrame) {
  const std::string path = DeskFrame(0);
  if (path.empty()) GTEST_SKIP() << "SKIPPED: ../shared/data not found";
  cv::Mat gray = cv::imread(path, cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(gray.empty());
  CheckRotation90Exact(gray(cv::Rect(0, 0, 640, 465)).clone());
}

// Defaults on a full 640 x 480 frame rotated by 90 degrees (the pyramid's resampling is not exactly
// symmetric): most keypoints reappear within 1 px with orientation + 90 and a close descriptor.
TEST(Surf, Rotation90DefaultsRealFrame) {
  cv::Mat gray = Texture(640, 480, 9);
  const std::string path = DeskFrame(2);
  if (!path.empty()) gray = cv::imread(path, cv::IMREAD_GRAYSCALE);
  cv::Mat rotated;
  cv::rotate(gray, rotated, cv::ROTATE_90_CLOCKWISE);
  const FeatureSet a = DetectSurf(gray);
  const FeatureSet b = DetectSurf(rotated);
  ASSERT_GT(a.size(), 300u);
  int repeated = 0, matched = 0, angle_ok = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    const Keypoint& ka = a.keypoints[i];
    int j = -1;
    const Keypoint* kb = Nearest(b, gray.rows - 1 - ka.y, ka.x, 1.0f, &j);
    if (kb == nullptr) continue;
    ++repeated;
    double d_angle = std::fmod(kb->angle_deg - ka.angle_deg - 90.0 + 720.0, 360.0);
    if (d_angle > 180.0) d_angle -= 360.0;
    if (std::abs(d_angle) < 10.0) ++angle_ok;
    if (DescriptorDistance(a.descriptors, static_cast<int>(i), b.descriptors, j) < 0.3f) ++matched;
  }
  EXPECT_GE(repeated, 0.75 * a.size()) << repeated << " of " << a.size();
  EXPECT_GE(matched, 0.75 * repeated) << matched << " of " << repeated;
  EXPECT_GE(angle_ok, 0.8 * repeated) << angle_ok << " of " << repeated;
}

TEST(Surf, DescriptorsAreUnitLengthAndExtendedHas128) {
  const cv::Mat img = Texture(320, 240, 3);
  std::vector<FeatureSet> f64;
  for (bool msurf : {false, true}) {
    SurfOptions o;
    o.msurf = msurf;
    f64.push_back(DetectSurf(img, o));
    o.extended = true;
    const FeatureSet f128 = DetectSurf(img, o);
    const FeatureSet& f = f64.back();
    ASSERT_GT(f.size(), 20u);
    ASSERT_EQ(f.size(), f128.size());  // detection does not depend on the descriptor
    EXPECT_EQ(f128.descriptors.cols, 128);
    EXPECT_TRUE(f.descriptors.isContinuous());
    for (int i = 0; i < f.descriptors.rows; ++i) {
      EXPECT_NEAR(cv::norm(f.descriptors.row(i)), 1.0, 1e-4);
      EXPECT_NEAR(cv::norm(f128.descriptors.row(i)), 1.0, 1e-4);
      EXPECT_EQ(f.keypoints[i].x, f128.keypoints[i].x);
    }
  }
  // M-SURF leaves the keypoints (orientation included) and changes the descriptor.
  ASSERT_EQ(f64[0].size(), f64[1].size());
  double diff = 0.0;
  for (size_t i = 0; i < f64[0].size(); ++i) {
    const Keypoint &kp = f64[0].keypoints[i], &km = f64[1].keypoints[i];
    EXPECT_TRUE(kp.x == km.x && kp.y == km.y && kp.size == km.size && kp.angle_deg == km.angle_deg) << i;
    diff += DescriptorDistance(f64[0].descriptors, static_cast<int>(i), f64[1].descriptors, static_cast<int>(i));
  }
  EXPECT_GT(diff / f64[0].size(), 0.2);  // a different descriptor, not the paper's renamed
}

// Paper scale space: a shift by a multiple of every sampling step gives the same keypoints and
// bit-identical descriptors where the windows lie inside both images.
TEST(Surf, UprightHasNoOrientationAndIsTranslationCovariant) {
  const cv::Mat img = Texture(320, 240, 5);
  SurfOptions o = SurfOptions::Paper();
  o.upright = true;
  const FeatureSet f = DetectSurf(img, o);
  ASSERT_GT(f.size(), 20u);
  for (const Keypoint& k : f.keypoints) EXPECT_EQ(k.angle_deg, -1.f);
  // Shift by 16 px (a multiple of every sampling step): same keypoints, same descriptors.
  cv::Mat shifted(img.rows, img.cols, CV_8UC1, cv::Scalar(0));
  img(cv::Rect(0, 0, img.cols - 16, img.rows)).copyTo(shifted(cv::Rect(16, 0, img.cols - 16, img.rows)));
  const FeatureSet g = DetectSurf(shifted, o);
  int same = 0, interior = 0;
  for (size_t i = 0; i < f.size(); ++i) {
    const Keypoint& k = f.keypoints[i];
    if (k.x < 10.f * k.size + 16 || k.x > img.cols - 16 - 10.f * k.size) continue;  // window inside both
    if (k.y < 10.f * k.size || k.y > img.rows - 10.f * k.size) continue;
    ++interior;
    int j = -1;
    if (Nearest(g, k.x + 16.f, k.y, 1e-3f, &j) &&
        DescriptorDistance(f.descriptors, static_cast<int>(i), g.descriptors, j) < 1e-5f)
      ++same;
  }
  ASSERT_GT(interior, 5);
  EXPECT_EQ(same, interior);
}

TEST(Surf, MaxKeypointsKeepsTheStrongest) {
  const cv::Mat img = Texture(640, 480, 11);
  SurfOptions o;
  o.hessian_threshold = 1.0;
  o.max_keypoints = 0;
  const FeatureSet all = DetectSurf(img, o);
  ASSERT_GT(all.size(), 300u);
  o.max_keypoints = 200;
  const FeatureSet capped = DetectSurf(img, o);
  ASSERT_EQ(capped.size(), 200u);
  for (size_t i = 0; i < capped.size(); ++i) {
    EXPECT_EQ(capped.keypoints[i].x, all.keypoints[i].x);
    EXPECT_EQ(capped.keypoints[i].y, all.keypoints[i].y);
    EXPECT_EQ(capped.keypoints[i].response, all.keypoints[i].response);
    if (i > 0) {
      EXPECT_GE(capped.keypoints[i - 1].response, capped.keypoints[i].response);
    }
  }
  EXPECT_EQ(cv::norm(capped.descriptors, all.descriptors.rowRange(0, 200), cv::NORM_INF), 0.0);
}

TEST(Surf, BucketingSpreadsKeypointsOverTheGrid) {
  // Strong texture in the left quarter, weak texture elsewhere: without bucketing the cap is all
  // taken on the left.
  cv::Mat img = Texture(640, 480, 13);
  cv::Mat weak;
  img.convertTo(weak, CV_8U, 0.25, 96);
  img(cv::Rect(0, 0, 160, 480)).copyTo(weak(cv::Rect(0, 0, 160, 480)));
  SurfOptions o;
  o.hessian_threshold = 0.5;
  o.max_keypoints = 160;
  const FeatureSet plain = DetectSurf(weak, o);
  o.grid_cols = 4;
  o.grid_rows = 4;
  o.grid_fill = false;
  const FeatureSet bucketed = DetectSurf(weak, o);
  o.grid_fill = true;
  const FeatureSet filled = DetectSurf(weak, o);
  auto cell_counts = [](const FeatureSet& f) {
    std::vector<int> c(16, 0);
    for (const Keypoint& k : f.keypoints) c[std::min(3, int(k.y * 4 / 480)) * 4 + std::min(3, int(k.x * 4 / 640))]++;
    return c;
  };
  const std::vector<int> cp = cell_counts(plain), cb = cell_counts(bucketed);
  int plain_right = 0, bucket_right = 0;
  for (int cy = 0; cy < 4; ++cy)
    for (int cx = 1; cx < 4; ++cx) {
      plain_right += cp[cy * 4 + cx];
      bucket_right += cb[cy * 4 + cx];
    }
  for (int c : cb) EXPECT_LE(c, 10);  // quota 160 / 16
  EXPECT_LE(bucketed.size(), 160u);
  EXPECT_GT(bucket_right, plain_right + 40);
  EXPECT_EQ(filled.size(), 160u);
  for (size_t i = 1; i < filled.size(); ++i) EXPECT_GE(filled.keypoints[i - 1].response, filled.keypoints[i].response);
}

TEST(Surf, DeterministicAcrossRunsAndThreadCounts) {
  cv::Mat img = Texture(640, 480, 17);
  const std::string path = DeskFrame(4);
  if (!path.empty()) img = cv::imread(path, cv::IMREAD_COLOR);
  SurfOptions o;
  const FeatureSet a = DetectSurf(img, o);
  const FeatureSet b = DetectSurf(img, o);
  o.threads = 2;
  const FeatureSet c = DetectSurf(img, o);
  ASSERT_GT(a.size(), 100u);
  for (const FeatureSet* f : {&b, &c}) {
    ASSERT_EQ(f->size(), a.size());
    for (size_t i = 0; i < a.size(); ++i) {  // field by field: the struct has a padding byte
      const Keypoint &p = a.keypoints[i], &q = f->keypoints[i];
      ASSERT_TRUE(p.x == q.x && p.y == q.y && p.size == q.size && p.angle_deg == q.angle_deg &&
                  p.response == q.response && p.octave == q.octave && p.laplacian_sign == q.laplacian_sign)
          << i;
    }
    ASSERT_EQ(std::memcmp(a.descriptors.data, f->descriptors.data, a.descriptors.total() * sizeof(float)), 0);
  }
}

TEST(Surf, RealFrameKeypointCountWithDefaults) {
  const std::string path = DeskFrame(0);
  if (path.empty()) GTEST_SKIP() << "SKIPPED: ../shared/data not found";
  const FeatureSet f = DetectSurf(cv::imread(path, cv::IMREAD_COLOR));
  EXPECT_GE(f.size(), 500u);
  EXPECT_LE(f.size(), 1500u);
  for (const Keypoint& k : f.keypoints) {
    EXPECT_GE(k.angle_deg, 0.f);
    EXPECT_LT(k.angle_deg, 360.f);
    EXPECT_TRUE(k.laplacian_sign == 1 || k.laplacian_sign == -1);
    EXPECT_GE(k.x, 0.f);
    EXPECT_LE(k.x, 639.f);
  }
}

TEST(Surf, InputImageIsNotModified) {
  for (const SurfOptions& o : {SurfOptions(), SurfOptions::Paper()}) {
    const cv::Mat img = Texture(320, 240, 23);
    const cv::Mat copy = img.clone();
    DetectSurf(img, o);
    EXPECT_EQ(cv::norm(img, copy, cv::NORM_INF), 0.0);
  }
}

// mirror_border: a blob 13 px from the left border (sigma 4: found on pyramid level 2-3, where the
// largest filter needs 11 level px = 17-22 px) is found with the mirrored border, not without it.
TEST(Surf, MirroredBorderFindsBlobsNearTheBorder) {
  const double cx = 13.2, cy = 100.4, sigma = 4.0;
  SurfOptions o;
  o.max_keypoints = 0;
  const FeatureSet mirrored = DetectSurf(Blob(200, cx, cy, sigma, -100.0), o);
  const Keypoint* k = Nearest(mirrored, cx, cy, 0.5f);
  ASSERT_NE(k, nullptr);
  EXPECT_NEAR(k->size / 2.0 / sigma, 0.9, 0.08);
  o.mirror_border = false;
  const FeatureSet inside = DetectSurf(Blob(200, cx, cy, sigma, -100.0), o);
  EXPECT_EQ(Nearest(inside, cx, cy, 3.f), nullptr);
  // No keypoint closer to the border than border_margin level px (level 0: 5 px).
  o = SurfOptions();
  o.max_keypoints = 0;
  for (const Keypoint& kp : DetectSurf(Texture(320, 240, 29), o).keypoints) {
    EXPECT_GE(kp.x, 4.99f);
    EXPECT_GE(kp.y, 4.99f);
    EXPECT_LE(kp.x, 320 - 1 - 4.99f);
    EXPECT_LE(kp.y, 240 - 1 - 4.99f);
  }
}

// The same blob in the image enlarged 2x: found at the mapped position with twice the scale.
TEST(Surf, BlobInTheImageEnlarged2xHasTwiceTheScale) {
  for (double sigma : {2.5, 5.0}) {
    const double cx = 64.3, cy = 63.6;
    const cv::Mat a = Blob(128, cx, cy, sigma, -100.0);
    cv::Mat b;
    cv::resize(a, b, cv::Size(256, 256), 0, 0, cv::INTER_LINEAR);  // pixel x -> 2 x + 0.5
    SurfOptions o;
    o.max_keypoints = 0;
    const FeatureSet fa = DetectSurf(a, o), fb = DetectSurf(b, o);
    ASSERT_FALSE(fa.empty());
    ASSERT_FALSE(fb.empty());
    const Keypoint& ka = fa.keypoints[0];
    const Keypoint& kb = fb.keypoints[0];
    EXPECT_NEAR(kb.x, 2 * ka.x + 0.5, 0.4) << "sigma " << sigma;
    EXPECT_NEAR(kb.y, 2 * ka.y + 0.5, 0.4) << "sigma " << sigma;
    EXPECT_NEAR(kb.size / ka.size, 2.0, 0.2) << "sigma " << sigma;
  }
}

// A real frame zoomed 2x about its centre (the features_homography "scale 2" case): the keypoints
// of A that fall in B are found in B within 1.5 px (A pixels) with about twice the scale, and the
// mirrored border is what makes the ones near B's border repeat.
double Zoom2xRepeatability(const cv::Mat& a, const SurfOptions& o) {
  const cv::Point2d c((a.cols - 1) * 0.5, (a.rows - 1) * 0.5);
  cv::Mat b;
  cv::warpAffine(a, b, cv::getRotationMatrix2D(c, 0.0, 2.0), a.size(), cv::INTER_LINEAR);
  const FeatureSet fa = DetectSurf(a, o), fb = DetectSurf(b, o);
  int common = 0, repeated = 0;
  for (const Keypoint& k : fa.keypoints) {
    const double bx = 2 * (k.x - c.x) + c.x, by = 2 * (k.y - c.y) + c.y;
    if (bx < 5 || by < 5 || bx > a.cols - 6 || by > a.rows - 6) continue;
    ++common;
    const Keypoint* kb = Nearest(fb, static_cast<float>(bx), static_cast<float>(by), 3.f);
    if (kb != nullptr && std::abs(kb->size / k.size - 2.0) < 0.4) ++repeated;
  }
  EXPECT_GT(common, 50);
  return repeated / std::max(1.0, double(common));
}

TEST(Surf, RealFrameZoom2xRepeatsWithTwiceTheScale) {
  const std::string path = DeskFrame(0);
  if (path.empty()) GTEST_SKIP() << "SKIPPED: ../shared/data not found";
  const cv::Mat a = cv::imread(path, cv::IMREAD_GRAYSCALE);
  SurfOptions o;
  o.max_keypoints = 0;
  const double with_mirror = Zoom2xRepeatability(a, o);
  o.mirror_border = false;
  const double without = Zoom2xRepeatability(a, o);
  EXPECT_GE(with_mirror, 0.75);
  EXPECT_GT(with_mirror, without + 0.04) << with_mirror << " vs " << without;
}

// Keypoints of a real frame rotated by 30 degrees (not a multiple of 90: the box filters and the
// sampling grid are not rotation-symmetric): orientation error (degrees) of the repeated keypoints,
// median and fraction within 10 degrees, and the median descriptor distance of those within 5.
struct Rotation30 {
  double median_error = 180.0, within10 = 0.0, median_distance = 2.0;
};
Rotation30 MeasureRotation30(const cv::Mat& a, const SurfOptions& o) {
  const cv::Point2d c((a.cols - 1) * 0.5, (a.rows - 1) * 0.5);
  const cv::Mat R = cv::getRotationMatrix2D(c, -30.0, 1.0);  // (x, y) -> rotated by +30 deg, y down
  cv::Mat b;
  cv::warpAffine(a, b, R, a.size(), cv::INTER_LINEAR);
  const FeatureSet fa = DetectSurf(a, o), fb = DetectSurf(b, o);
  std::vector<double> errors, dists;
  for (size_t i = 0; i < fa.size(); ++i) {
    const Keypoint& k = fa.keypoints[i];
    const double bx = R.at<double>(0, 0) * k.x + R.at<double>(0, 1) * k.y + R.at<double>(0, 2);
    const double by = R.at<double>(1, 0) * k.x + R.at<double>(1, 1) * k.y + R.at<double>(1, 2);
    if (bx < 30 || by < 30 || bx > a.cols - 31 || by > a.rows - 31) continue;
    int j = -1;
    const Keypoint* kb = Nearest(fb, static_cast<float>(bx), static_cast<float>(by), 1.f, &j);
    if (kb == nullptr || std::abs(kb->size / k.size - 1.0) > 0.1) continue;
    double d = std::fmod(kb->angle_deg - k.angle_deg - 30.0 + 720.0, 360.0);
    if (d > 180.0) d -= 360.0;
    errors.push_back(std::abs(d));
    if (std::abs(d) < 5.0) dists.push_back(DescriptorDistance(fa.descriptors, static_cast<int>(i), fb.descriptors, j));
  }
  EXPECT_GT(errors.size(), 100u);
  Rotation30 r;
  if (errors.empty() || dists.empty()) return r;
  std::sort(errors.begin(), errors.end());
  std::sort(dists.begin(), dists.end());
  r.median_error = errors[errors.size() / 2];
  r.within10 = double(std::lower_bound(errors.begin(), errors.end(), 10.0) - errors.begin()) / errors.size();
  r.median_distance = dists[dists.size() / 2];
  return r;
}

// gradients_from_levels: the level's gradient at the exact sample positions follows the rotation
// more closely than the paper's Haar wavelets (4 s / 2 s differences on the input image at rounded
// positions), in orientation and in descriptor.
TEST(Surf, Rotation30OrientationAndDescriptorFollowTheRotation) {
  const std::string path = DeskFrame(1);
  if (path.empty()) GTEST_SKIP() << "SKIPPED: ../shared/data not found";
  const cv::Mat a = cv::imread(path, cv::IMREAD_GRAYSCALE);
  SurfOptions o;
  const Rotation30 levels = MeasureRotation30(a, o);
  o.gradients_from_levels = false;
  const Rotation30 haar = MeasureRotation30(a, o);
  EXPECT_LE(levels.median_error, 3.0);
  EXPECT_GE(levels.within10, 0.8);
  EXPECT_LE(haar.median_error, 6.0);
  EXPECT_GE(haar.within10, 0.65);
  EXPECT_LT(levels.median_error, 0.75 * haar.median_error);
  EXPECT_LT(levels.median_distance, 0.75 * haar.median_distance);
}

// The AVX2 orientation is the scalar one bit for bit: every sample's gradient, weight and bin are
// computed with the same operations and summed in the same order. Positions cover the interior,
// the borders (samples outside the image), sub-pixel offsets and scales from 0.7 to 9 px, on a
// real frame when the shared data is there and on a synthetic texture.
TEST(Surf, OrientationSimdMatchesScalar) {
  std::vector<cv::Mat> images = {Texture(320, 240, 3)};
  const std::string path = DeskFrame(1);
  if (!path.empty()) images.push_back(cv::imread(path, cv::IMREAD_GRAYSCALE));
  for (const cv::Mat& img : images) {
    cv::Mat level;
    cv::GaussianBlur(img, level, cv::Size(0, 0), 1.7);
    std::mt19937 rng(4);
    std::uniform_real_distribution<float> ux(-5.f, level.cols + 5.f), uy(-5.f, level.rows + 5.f), us(0.7f, 9.f);
    std::vector<cv::Vec3f> at;
    for (int i = 0; i < 3000; ++i) at.push_back({ux(rng), uy(rng), us(rng)});
    at.push_back({0.f, 0.f, 1.f});
    at.push_back({static_cast<float>(level.cols - 1), static_cast<float>(level.rows - 1), 2.f});
    const std::vector<float> scalar = SurfOrientationsForTest(level, at, false);
    const std::vector<float> simd = SurfOrientationsForTest(level, at, true);
    ASSERT_EQ(scalar.size(), simd.size());
    int differ = 0;
    for (size_t i = 0; i < at.size(); ++i) differ += std::memcmp(&scalar[i], &simd[i], sizeof(float)) != 0;
    EXPECT_EQ(differ, 0) << "of " << at.size();
  }
}

// The descriptor (register-summed fast path for the paper's layout) against the definition
// computed here in double precision: 20 x 20 samples at s spacing on the window rotated by the
// keypoint's angle, the level's central-difference gradient bilinearly interpolated, rotated into
// the keypoint's frame, Gaussian weights (sigma 3.3 s), (sum dx, sum dy, sum |dx|, sum |dy|) per 5 x 5
// sub-region, unit length. Float rounding aside they agree; a wrong sub-region, weight or
// rotation does not.
TEST(Surf, DescriptorMatchesItsDefinition) {
  cv::Mat level;
  cv::GaussianBlur(Texture(320, 240, 6), level, cv::Size(0, 0), 1.7);
  auto grad = [&](double x, double y, double* gx, double* gy) {
    const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
    const double fx = x - x0, fy = y - y0;
    auto g = [&](int u, int v, int axis) {
      if (u < 1 || v < 1 || u >= level.cols - 1 || v >= level.rows - 1) return 0.0;
      return axis == 0 ? double(level.at<uint8_t>(v, u + 1)) - level.at<uint8_t>(v, u - 1)
                       : double(level.at<uint8_t>(v + 1, u)) - level.at<uint8_t>(v - 1, u);
    };
    for (int axis = 0; axis < 2; ++axis) {
      const double val = (1 - fx) * (1 - fy) * g(x0, y0, axis) + fx * (1 - fy) * g(x0 + 1, y0, axis) +
                         (1 - fx) * fy * g(x0, y0 + 1, axis) + fx * fy * g(x0 + 1, y0 + 1, axis);
      *(axis == 0 ? gx : gy) = val;
    }
  };
  std::mt19937 rng(9);
  std::uniform_real_distribution<float> ux(40.f, 280.f), uy(40.f, 200.f), us(0.8f, 1.6f), ua(0.f, 360.f);
  std::vector<cv::Vec4f> at;
  for (int i = 0; i < 200; ++i) at.push_back({ux(rng), uy(rng), us(rng), ua(rng)});
  const cv::Mat ours = SurfDescriptorsForTest(level, at);
  double worst = 0;
  for (size_t i = 0; i < at.size(); ++i) {
    const double cx = at[i][0], cy = at[i][1], s = at[i][2], a = at[i][3] * M_PI / 180;
    const double co = std::cos(a), si = std::sin(a);
    std::vector<double> ref(64, 0.0);
    for (int k = 0; k < 20; ++k)
      for (int m = 0; m < 20; ++m) {
        const double tu = (m - 9.5) * s, tv = (k - 9.5) * s;  // along the window row, column
        const double x = cx + tu * co - tv * si, y = cy + tu * si + tv * co;
        double rx = 0, ry = 0;
        grad(x, y, &rx, &ry);
        const double dx = rx * co + ry * si, dy = -rx * si + ry * co;
        const double w = std::exp(-(tu * tu + tv * tv) / (2 * 3.3 * 3.3 * s * s));
        double* d = &ref[((k / 5) * 4 + m / 5) * 4];
        d[0] += w * dx, d[1] += w * dy, d[2] += std::abs(w * dx), d[3] += std::abs(w * dy);
      }
    double n2 = 0;
    for (double v : ref) n2 += v * v;
    for (int j = 0; j < 64; ++j) worst = std::max(worst, std::abs(ref[j] / std::sqrt(n2) - ours.at<float>(int(i), j)));
  }
  EXPECT_LT(worst, 2e-4);
}

TEST(SelectKeypoints, TiesAreBrokenByPosition) {
  std::vector<Keypoint> kps(4);
  kps[0].response = 1.f, kps[0].y = 5.f, kps[0].x = 1.f;
  kps[1].response = 2.f;
  kps[2].response = 1.f, kps[2].y = 5.f, kps[2].x = 0.f;
  kps[3].response = 1.f, kps[3].y = 4.f;
  EXPECT_EQ(SelectKeypoints(kps, 10, 10, 0, 0, 0, true), (std::vector<int>{1, 3, 2, 0}));
  EXPECT_EQ(SelectKeypoints(kps, 10, 10, 2, 0, 0, true), (std::vector<int>{1, 3}));
}

}  // namespace
}  // namespace recon
