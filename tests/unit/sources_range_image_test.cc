// Range and bearing-angle images: BA values on a hand-made plane and corner (angles worked out by
// hand in the comments), the ring and spherical layouts on synthetic clouds with known pixels, the
// organised 3DTK scans, and our image against pcl::BearingAngleImage on the same cloud.
#include <gtest/gtest.h>

#include <cmath>
#include <numeric>
#include <random>

#ifdef RECON_TEST_WITH_PCL
#include <pcl/range_image/bearing_angle_image.h>
#endif

#include "pipeline/core/error.h"
#include "pipeline/sources/range_image.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

constexpr double kDeg = 180.0 / M_PI;

// An organised cloud from rows of points, all valid.
void Grid(const std::vector<std::vector<cv::Vec3f>>& rows, cv::Mat* points, cv::Mat* valid) {
  *points = cv::Mat(static_cast<int>(rows.size()), static_cast<int>(rows[0].size()), CV_32FC3);
  *valid = cv::Mat(points->size(), CV_8UC1, cv::Scalar(255));
  for (int r = 0; r < points->rows; ++r)
    for (int c = 0; c < points->cols; ++c) points->at<cv::Vec3f>(r, c) = rows[r][c];
}

TEST(BearingAngle, PlaneFacingTheSensor) {
  // Plane z = 2 seen along +z. Horizontal neighbours p = (0,0,2), q = (0.2,0,2): p - q is
  // perpendicular to the beam: 90 deg. p = (0.2,0,2), q = (0.4,0,2): cos BA = (p-q).p/(|p||p-q|)
  // = -0.04 / (2.00998 * 0.2) = -0.0995, BA = 95.71 deg (90 + the 5.71 deg the beam is off the normal).
  // Diagonal p = (0,0,2), q = (0.2,0.2,2): 90 deg; vertical p = (0.2,0,2), q = (0.2,0.2,2): 90 deg.
  cv::Mat P, V;
  Grid({{{0, 0, 2}, {0.2f, 0, 2}, {0.4f, 0, 2}}, {{0, 0.2f, 2}, {0.2f, 0.2f, 2}, {0.4f, 0.2f, 2}}}, &P, &V);
  const cv::Mat h = BearingAngleImage(P, V, BearingNeighbour::kHorizontal);
  const cv::Mat d = BearingAngleImage(P, V, BearingNeighbour::kDiagonal);
  const cv::Mat v = BearingAngleImage(P, V, BearingNeighbour::kVertical);
  EXPECT_NEAR(h.at<float>(0, 0) * kDeg, 90.0, 1e-4);
  EXPECT_NEAR(h.at<float>(0, 1) * kDeg, 95.7106, 1e-3);
  EXPECT_NEAR(d.at<float>(0, 0) * kDeg, 90.0, 1e-4);
  EXPECT_NEAR(v.at<float>(0, 1) * kDeg, 90.0, 1e-4);
  // No neighbour: last column (horizontal, diagonal) and last row (vertical, diagonal) are 0.
  EXPECT_EQ(h.at<float>(0, 2), 0.f);
  EXPECT_EQ(d.at<float>(1, 0), 0.f);
  EXPECT_EQ(v.at<float>(1, 0), 0.f);
  // Diagonal p = (0.2,0,2), q = (0.4,0.2,2): cos BA = -0.04 / (2.00998 * 0.28284) = -0.07036, 94.03 deg.
  EXPECT_NEAR(d.at<float>(0, 1) * kDeg, 94.0347, 1e-3);
  // 8-bit: round(BA * 255 / pi): 90 deg -> 127.5 -> 128 (rounding half away from zero) or 127.
  const cv::Mat u8 = BearingAngleToU8(h);
  EXPECT_NEAR(u8.at<uint8_t>(0, 0), 127.5, 0.5 + 1e-9);
  EXPECT_EQ(u8.at<uint8_t>(0, 1), static_cast<uint8_t>(std::lround(95.7106 * 255 / 180)));
}

TEST(BearingAngle, CornerBetweenFrontAndSideWall) {
  // One scan line: front wall z = 2 (x = 0, 0.5), corner (1,0,2), side wall x = 1 (z = 1.5, 1).
  //  (0,0,2)->(0.5,0,2): 90 deg. (0.5,0,2)->(1,0,2): cos = -0.25 / (2.0616 * 0.5) = -1/sqrt(17), 104.04 deg.
  //  (1,0,2)->(1,0,1.5): cos = 1 / (2.2361 * 0.5) = 2/sqrt(5), 26.57 deg.
  //  (1,0,1.5)->(1,0,1): cos = 0.75 / (1.8028 * 0.5) = 1.5/sqrt(3.25), 33.69 deg.
  cv::Mat P, V;
  Grid({{{0, 0, 2}, {0.5f, 0, 2}, {1, 0, 2}, {1, 0, 1.5f}, {1, 0, 1}}}, &P, &V);
  const cv::Mat h = BearingAngleImage(P, V, BearingNeighbour::kHorizontal);
  EXPECT_NEAR(h.at<float>(0, 0) * kDeg, 90.0, 1e-4);
  EXPECT_NEAR(h.at<float>(0, 1) * kDeg, std::acos(-1 / std::sqrt(17.0)) * kDeg, 1e-4);
  EXPECT_NEAR(h.at<float>(0, 1) * kDeg, 104.036, 1e-3);
  EXPECT_NEAR(h.at<float>(0, 2) * kDeg, 26.565, 1e-3);
  EXPECT_NEAR(h.at<float>(0, 3) * kDeg, 33.690, 1e-3);
  // An invalid neighbour leaves the pixel at 0.
  V.at<uint8_t>(0, 3) = 0;
  const cv::Mat h2 = BearingAngleImage(P, V, BearingNeighbour::kHorizontal);
  EXPECT_EQ(h2.at<float>(0, 2), 0.f);
  EXPECT_EQ(h2.at<float>(0, 3), 0.f);
  EXPECT_GT(h2.at<float>(0, 1), 0.f);
}

// A 8-beam spinning sensor (z up) looking at a cylinder of radius 10 m around it: beam b has
// elevation -15 + 3 b deg (b = 0 lowest), 360 firings at the 1-degree bin centres.
LaserScan RingCloud(bool with_ring_field, std::vector<std::pair<int, int>>* pixel_of_point) {
  LaserScan s;
  for (int f = 0; f < 360; ++f) {
    // Scanner order: azimuth from just above 0 increasing through +-180 back to just below 0.
    double az = (f + 0.5) * M_PI / 180.0;
    if (az > M_PI) az -= 2 * M_PI;
    for (int b = 7; b >= 0; --b) {
      const double el = (-15 + 3 * b) * M_PI / 180.0;
      const double rng = 10.0 / std::cos(el);
      s.points.emplace_back(rng * std::cos(el) * std::cos(az), rng * std::cos(el) * std::sin(az), rng * std::sin(el));
      s.valid.push_back(1);
      if (with_ring_field) s.ring.push_back(b);
      // Expected pixel: row 7 - b (highest first), column floor((180 - az_deg) / 1).
      pixel_of_point->push_back({7 - b, static_cast<int>(std::floor(180.0 - az * 180.0 / M_PI))});
    }
  }
  s.width = static_cast<int>(s.size());
  return s;
}

TEST(RangeImage, RingLayoutPutsEveryPointInItsPixel) {
  for (bool ring_field : {true, false}) {
    std::vector<std::pair<int, int>> want;
    LaserScan s = RingCloud(ring_field, &want);
    if (!ring_field) {
      // Scanner order for the line rule: one beam after another, each a full turn from azimuth 0.
      LaserScan by_line;
      std::vector<std::pair<int, int>> w2;
      for (int b = 7; b >= 0; --b)
        for (size_t i = 0; i < s.size(); ++i)
          if (want[i].first == 7 - b) {
            by_line.points.push_back(s.points[i]);
            by_line.valid.push_back(1);
            w2.push_back(want[i]);
          }
      s = by_line;
      want = w2;
    }
    s.valid[5] = 0;  // a no-return: its pixel is invalid but keeps its beam
    LaserImageOptions o;
    o.layout = "rings";
    o.resolution_deg = 1.0;
    const RangeImage im = BuildRangeImage(s, o);
    ASSERT_EQ(im.rows(), 8) << ring_field;
    ASSERT_EQ(im.cols(), 360);
    EXPECT_EQ(cv::countNonZero(im.valid), 8 * 360 - 1);
    for (size_t i = 0; i < s.size(); ++i) {
      const auto [r, c] = want[i];
      const cv::Vec3f p = im.points.at<cv::Vec3f>(r, c);
      if (i == 5) {
        EXPECT_EQ(im.valid.at<uint8_t>(r, c), 0);
        const cv::Vec3f d = im.directions.at<cv::Vec3f>(r, c);
        const Eigen::Vector3f beam = s.points[i].normalized();
        EXPECT_LT((Eigen::Vector3f(d[0], d[1], d[2]) - beam).norm(), 1e-5);
        continue;
      }
      EXPECT_LT((Eigen::Vector3f(p[0], p[1], p[2]) - s.points[i]).norm(), 1e-5) << i << " " << ring_field;
      EXPECT_NEAR(im.range_m.at<float>(r, c), s.points[i].norm(), 1e-4);
    }
  }
}

Eigen::Vector3f FromAngles(double az_deg, double el_deg, double range) {
  const double az = az_deg / kDeg, el = el_deg / kDeg;
  return Eigen::Vector3f(range * std::cos(el) * std::cos(az), range * std::cos(el) * std::sin(az),
                         range * std::sin(el));
}

TEST(RangeImage, SphericalLayoutAndRangeLimits) {
  LaserScan s;
  // Rows count down from the top edge at +30 deg, columns from azimuth +180 deg, 1 deg bins:
  // row floor(30 - el), column floor(180 - az).
  s.points = {FromAngles(0.3, 0.3, 5), FromAngles(90.6, -0.2, 2), FromAngles(0.7, 0.8, 0.5),
              FromAngles(-89.5, 18.4, 3)};
  s.valid = {1, 1, 1, 1};
  LaserImageOptions o;
  o.layout = "spherical";
  o.resolution_deg = 1.0;
  o.min_range_m = 1.0;
  const RangeImage im = BuildRangeImage(s, o);
  ASSERT_EQ(im.rows(), 60);
  ASSERT_EQ(im.cols(), 360);
  EXPECT_NEAR(im.range_m.at<float>(29, 179), 5.f, 1e-5);  // 29.7, 179.7
  EXPECT_NEAR(im.range_m.at<float>(30, 89), 2.f, 1e-5);   // 30.2, 89.4
  EXPECT_NEAR(im.range_m.at<float>(11, 269), 3.f, 1e-5);  // 11.6, 269.5
  // The third point is nearer than min_range_m; it shares the first one's pixel and must not replace it.
  EXPECT_EQ(cv::countNonZero(im.valid), 3);
  // Empty pixels get the bin-centre beam: row 0, column 0 is elevation 29.5, azimuth 179.5 deg.
  const cv::Vec3f d = im.directions.at<cv::Vec3f>(0, 0);
  EXPECT_NEAR(d[2], std::sin(29.5 * M_PI / 180), 1e-5);
  EXPECT_NEAR(std::atan2(d[1], d[0]) * kDeg, 179.5, 1e-3);
  o.elevation_max_deg = -40;
  EXPECT_THROW(o.Check(), ConfigError);
}

TEST(RangeImage, OrganisedNeedsALineLength) {
  LaserScan s;
  s.points.assign(6, Eigen::Vector3f(0, 0, 1));
  s.valid.assign(6, 1);
  LaserImageOptions o;
  EXPECT_THROW(BuildRangeImage(s, o, "x.3d"), InputError);
  o.line_length = 4;
  EXPECT_THROW(BuildRangeImage(s, o, "x.3d"), InputError);
  o.line_length = 3;
  const RangeImage im = BuildRangeImage(s, o);
  EXPECT_EQ(im.rows(), 2);
  EXPECT_EQ(im.cols(), 3);
}

TEST(RangeImage, Organised3dtkScans) {
  RECON_REQUIRE_DATASET(root, "3dtk_slam6d_example_scans");
  const LaserScan s = ReadLaserScan(root + "/scan000.3d");
  const RangeImage im = BuildRangeImage(s, LaserImageOptions{});
  ASSERT_EQ(im.rows(), 226);
  ASSERT_EQ(im.cols(), 360);
  EXPECT_EQ(cv::countNonZero(im.valid), 81360 - 1481);
  // Every pixel has a beam (no-returns keep theirs), and point = range * beam where valid.
  int with_beam = 0;
  for (int r = 0; r < im.rows(); ++r)
    for (int c = 0; c < im.cols(); ++c) {
      const cv::Vec3f d = im.directions.at<cv::Vec3f>(r, c);
      with_beam += cv::norm(d) > 0.99;
      if (im.valid.at<uint8_t>(r, c)) {
        const cv::Vec3f p = im.points.at<cv::Vec3f>(r, c);
        ASSERT_LT(cv::norm(p - d * im.range_m.at<float>(r, c)), 1e-4);
      }
    }
  EXPECT_EQ(with_beam, 81360);
  // Bearing angles of the valid pairs lie in (0, pi); most of the image is defined.
  const cv::Mat ba = BearingAngleImage(im.points, im.valid);
  double lo, hi;
  cv::minMaxLoc(ba, &lo, &hi);
  EXPECT_GE(lo, 0.0);
  EXPECT_LT(hi, M_PI);
  EXPECT_GT(cv::countNonZero(ba), 70000);
}

TEST(BearingAngle, MatchesPclBearingAngleImage) {
#ifndef RECON_TEST_WITH_PCL
  GTEST_SKIP() << "built without PCL";
#else
  // A smooth random surface seen by an organised 40 x 60 scanner (all points valid).
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-0.05f, 0.05f);
  const int rows = 40, cols = 60;
  cv::Mat P(rows, cols, CV_32FC3), V(rows, cols, CV_8UC1, cv::Scalar(255));
  pcl::PointCloud<pcl::PointXYZ> cloud(cols, rows);
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) {
      const double az = (c - cols / 2) * 0.01, el = (r - rows / 2) * 0.01;
      const double range = 3.0 + std::sin(c * 0.3) * 0.5 + std::cos(r * 0.2) * 0.3 + u(rng);
      const cv::Vec3f p(range * std::sin(az) * std::cos(el), range * std::sin(el), range * std::cos(az) * std::cos(el));
      P.at<cv::Vec3f>(r, c) = p;
      cloud.at(c, r) = pcl::PointXYZ(p[0], p[1], p[2]);
    }
  // libpcl_common is built for plain x86-64 (Eigen's 16-byte alignment, plain malloc) and this file
  // for x86-64-v3 (32-byte, Eigen's own aligned malloc): the points PCL allocates inside
  // generateBAImage cannot be freed here, so the image is deliberately never destroyed.
  pcl::BearingAngleImage& pcl_ba = *new pcl::BearingAngleImage;
  pcl_ba.generateBAImage(cloud);
  const cv::Mat ours = BearingAngleImage(P, V, BearingNeighbour::kAntiDiagonal);
  int exact = 0, total = 0;
  for (int r = 1; r < rows; ++r)
    for (int c = 0; c + 1 < cols; ++c) {
      // PCL's angle of the same pair, in degrees, and its grey value trunc(deg * 255 / 180).
      const double deg = pcl_ba.getAngle(cloud.at(c, r), cloud.at(c + 1, r - 1));
      ASSERT_NEAR(ours.at<float>(r, c) * kDeg, deg, 1e-3) << r << " " << c;
      const int grey = pcl_ba.at(c, r).r;
      const int ours_trunc = static_cast<int>(ours.at<float>(r, c) * kDeg * 255 / 180);
      ASSERT_LE(std::abs(grey - ours_trunc), 1);
      exact += grey == ours_trunc;
      ++total;
    }
  EXPECT_GT(exact, 0.99 * total);
#endif
}

}  // namespace
}  // namespace recon
