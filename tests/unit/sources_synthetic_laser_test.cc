// Synthetic laser scanner on ground truth: beams that hit the front wall (the plane y = 0) or the
// floor (z = 0) at the range the plane gives, every exact return on a scene surface, the range
// noise statistics, no-returns, moving people, determinism, the rings32 scan as a rings range image,
// and the uos folder round trip with its exact poses.
#include <gtest/gtest.h>

#include <cmath>

#include "pipeline/sources/laser_scan.h"
#include "pipeline/sources/range_image.h"
#include "pipeline/sources/synthetic_laser.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

struct Fixture {
  SyntheticOptions scene_opts;
  std::unique_ptr<SyntheticSession> session;
  Fixture() {
    scene_opts.trajectory = "trail";
    scene_opts.num_frames = 3;
    scene_opts.step_m = 0.1;
    session = std::make_unique<SyntheticSession>(scene_opts);
  }
  Rigid3d Pose(const SyntheticLaserOptions& o, int i) const {
    return session->trajectory()[i] * SyntheticLaserCamFromSensor(o);
  }
};

SyntheticLaserOptions Exact(const std::string& sensor) {
  SyntheticLaserOptions o;
  o.sensor = sensor;
  o.range_sigma_m = 0;
  if (sensor == "rings32") o.azimuth_steps = 360;
  return o;
}

TEST(SyntheticLaser, ExactReturnsLieOnTheSceneAndOnKnownPlanes) {
  const Fixture f;
  for (const std::string sensor : {"tilting_2d", "rings32"}) {
    const SyntheticLaserOptions o = Exact(sensor);
    const Rigid3d pose = f.Pose(o, 1);
    const LaserScan s = RenderSyntheticLaserScan(f.session->scene(), pose, o, 1, 0.0);
    ASSERT_EQ(s.size(), size_t(o.rows()) * o.cols());
    int on_wall = 0, on_floor = 0;
    for (int r = 0; r < o.rows(); ++r)
      for (int c = 0; c < o.cols(); ++c) {
        const size_t i = size_t(r) * o.cols() + c;
        ASSERT_TRUE(s.valid[i]) << sensor;  // a closed room: every beam returns within 30 m
        const Eigen::Vector3d beam = SyntheticLaserBeam(o, r, c);
        const Eigen::Vector3d p = s.points[i].cast<double>();
        ASSERT_LT((p.normalized() - beam).norm(), 1e-6);
        const Eigen::Vector3d w = pose.R() * p + pose.translation, d = pose.R() * beam;
        ASSERT_LT(f.session->scene().DistanceToSurface(w), 1e-4) << sensor << " " << r << " " << c;
        // Known planes: the front wall y = 0 and the floor z = 0: range = -origin_k / d_k.
        if (std::abs(w.y()) < 2e-6 && d.y() > 0) {
          EXPECT_NEAR(p.norm(), -pose.translation.y() / d.y(), 1e-4);
          ++on_wall;
        } else if (std::abs(w.z()) < 2e-6 && d.z() < 0) {
          EXPECT_NEAR(p.norm(), -pose.translation.z() / d.z(), 1e-4);
          ++on_floor;
        }
      }
    EXPECT_GT(on_wall, 100) << sensor;
    if (sensor == "rings32") EXPECT_GT(on_floor, 100);  // the tilting fan (+-25 deg) does not reach the floor
  }
}

TEST(SyntheticLaser, RangeNoiseStatisticsAndNoReturns) {
  const Fixture f;
  SyntheticLaserOptions o = Exact("tilting_2d"), noisy = o;
  noisy.range_sigma_m = 0.01;
  noisy.no_return_fraction = 0.1;
  const LaserScan a = RenderSyntheticLaserScan(f.session->scene(), f.Pose(o, 0), o, 0, 0.0);
  const LaserScan b = RenderSyntheticLaserScan(f.session->scene(), f.Pose(o, 0), noisy, 0, 0.0);
  double sum = 0, sum2 = 0;
  int n = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    if (!b.valid[i]) {
      EXPECT_NEAR(b.points[i].norm(), noisy.max_range_m, 1e-4);  // kept in place along its beam
      continue;
    }
    const double e = b.points[i].norm() - a.points[i].norm();
    sum += e;
    sum2 += e * e;
    ++n;
  }
  const double mean = sum / n, sd = std::sqrt(sum2 / n - mean * mean);
  EXPECT_LT(std::abs(mean), 3 * 0.01 / std::sqrt(n));
  EXPECT_NEAR(sd, 0.01, 0.0003);
  EXPECT_NEAR(1.0 - double(n) / a.size(), 0.1, 0.01);
  // Hits beyond max_range_m are no-returns.
  SyntheticLaserOptions short_range = o;
  short_range.max_range_m = 1.0;
  const LaserScan c = RenderSyntheticLaserScan(f.session->scene(), f.Pose(o, 0), short_range, 0, 0.0);
  size_t valid = 0;
  for (size_t i = 0; i < c.size(); ++i)
    if (c.valid[i]) {
      ASSERT_LE(c.points[i].norm(), 1.0 + 1e-5);
      ++valid;
    }
  EXPECT_GT(valid, 0u);
  EXPECT_LT(valid, c.size());
}

TEST(SyntheticLaser, DeterministicAndPeopleMove) {
  const Fixture f;
  SyntheticLaserOptions o;  // 1 cm noise
  o.people = 2;
  const LaserScan a = RenderSyntheticLaserScan(f.session->scene(), f.Pose(o, 0), o, 0, 0.0);
  const LaserScan b = RenderSyntheticLaserScan(f.session->scene(), f.Pose(o, 0), o, 0, 0.0);
  EXPECT_EQ(a.points, b.points);
  EXPECT_EQ(a.valid, b.valid);
  SyntheticLaserOptions other = o;
  other.seed = 2;
  EXPECT_NE(RenderSyntheticLaserScan(f.session->scene(), f.Pose(o, 0), other, 0, 0.0).points, a.points);
  // The people block part of the view, and they move between t = 0 and t = 1 s.
  SyntheticLaserOptions empty = o;
  empty.people = 0;
  const LaserScan no_people = RenderSyntheticLaserScan(f.session->scene(), f.Pose(o, 0), empty, 0, 0.0);
  const LaserScan later = RenderSyntheticLaserScan(f.session->scene(), f.Pose(o, 0), o, 0, 1.0);
  int nearer = 0, moved = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    nearer += a.points[i].norm() < no_people.points[i].norm() - 0.1;
    moved += std::abs(a.points[i].norm() - later.points[i].norm()) > 0.1;
  }
  EXPECT_GT(nearer, 200);
  EXPECT_GT(moved, 100);
}

TEST(SyntheticLaser, Rings32ScanIsItsOwnRingsRangeImage) {
  const Fixture f;
  const SyntheticLaserOptions o = Exact("rings32");
  const LaserScan s = RenderSyntheticLaserScan(f.session->scene(), f.Pose(o, 0), o, 0, 0.0);
  LaserImageOptions rings;
  rings.layout = "rings";
  rings.azimuth_bins = o.azimuth_steps;
  const RangeImage a = BuildRangeImage(s, rings), b = BuildRangeImage(s, LaserImageOptions{});
  ASSERT_EQ(a.rows(), 32);
  ASSERT_EQ(b.rows(), 32);
  ASSERT_EQ(a.cols(), b.cols());
  EXPECT_EQ(cv::norm(a.range_m, b.range_m, cv::NORM_INF), 0.0);
}

TEST(SyntheticLaser, UosFolderRoundTripWithExactPoses) {
  Fixture f;
  SyntheticLaserOptions o;
  o.lines = 20;
  o.points_per_line = 60;
  o.fan_deg = 180;
  testing::TempDir d;
  WriteSyntheticLaserFolder(f.scene_opts, o, d.path());
  const SessionSource s = OpenUosFolder(d.path());
  ASSERT_EQ(s.frames.size(), 3u);
  ASSERT_TRUE(s.has_ground_truth);
  const Rigid3d first_inv = f.Pose(o, 0).Inverse();
  for (int i = 0; i < 3; ++i) {
    const Rigid3d want = first_inv * f.Pose(o, i), got = *s.frames[i].world_from_cam;
    EXPECT_LT((want.translation - got.translation).norm(), 1e-9);
    EXPECT_LT((want.Inverse() * got).AngleRad(), 1e-9);
    const LaserScan back = LoadScan(s, s.frames[i]);
    const LaserScan rendered = RenderSyntheticLaserScan(f.session->scene(), f.Pose(o, i), o, i, i / f.scene_opts.fps);
    ASSERT_EQ(back.size(), rendered.size());
    EXPECT_EQ(back.line_length, o.points_per_line);
    EXPECT_EQ(back.valid, rendered.valid);
    for (size_t k = 0; k < back.size(); ++k)
      if (back.valid[k]) ASSERT_LT((back.points[k] - rendered.points[k]).norm(), 2e-4);
  }
  // The trail moves 0.1 m per frame along world x, the sensor's x (right).
  EXPECT_NEAR(s.frames[2].world_from_cam->translation.norm(), 0.2, 0.01);
}

}  // namespace
}  // namespace recon
