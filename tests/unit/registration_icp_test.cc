#include "pipeline/registration/icp.h"

#include <gtest/gtest.h>

#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <sstream>

#include "pipeline/core/error.h"
#include "pipeline/io/tum_trajectory.h"

namespace recon {
namespace {

constexpr double kDeg = M_PI / 180.0;

// Convex room seen from inside: region n . x <= c for every plane (world frame). Along a ray from
// inside, the visible surface is the nearest plane crossing, so depth is exact and analytic.
struct Plane {
  Eigen::Vector3d n;
  double c;
};

std::vector<Plane> Room() {
  return {
      {Eigen::Vector3d(0, 1, 0), 1.2},                       // floor (y down)
      {Eigen::Vector3d(0, -1, 0), 1.4},                      // ceiling
      {Eigen::Vector3d(-1, 0, 0.2).normalized(), 2.0},       // left wall, tilted
      {Eigen::Vector3d(1, 0.1, 0.25).normalized(), 1.8},     // right wall, tilted
      {Eigen::Vector3d(0.15, 0.1, 1).normalized(), 3.5},     // back wall
      {Eigen::Vector3d(0, 0.7, 0.7).normalized(), 2.2},      // ramp rising to the back
      {Eigen::Vector3d(-0.5, -0.3, 0.8).normalized(), 2.4},  // slanted panel, upper left
  };
}

Intrinsics SmallCamera() {
  Intrinsics K;
  K.width = 320;
  K.height = 240;
  K.fx = K.fy = 262.5;
  K.cx = 159.5;
  K.cy = 119.5;
  return K;
}

cv::Mat RenderDepth(const std::vector<Plane>& planes, const Rigid3d& world_from_cam, const Intrinsics& K) {
  cv::Mat depth(K.height, K.width, CV_32FC1, cv::Scalar(0));
  const Eigen::Matrix3d R = world_from_cam.R();
  const Eigen::Vector3d o = world_from_cam.translation;
  for (int v = 0; v < K.height; ++v)
    for (int u = 0; u < K.width; ++u) {
      const Eigen::Vector3d d = R * Eigen::Vector3d((u - K.cx) / K.fx, (v - K.cy) / K.fy, 1.0);
      double best = INFINITY;
      for (const Plane& p : planes) {
        const double nd = p.n.dot(d);
        if (nd <= 1e-12) continue;
        best = std::min(best, (p.c - p.n.dot(o)) / nd);
      }
      if (std::isfinite(best)) depth.at<float>(v, u) = float(best);  // camera-frame z of d is 1
    }
  return depth;
}

Rigid3d WorldFromTarget() {
  return Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(3.0 * kDeg, Eigen::Vector3d(0.2, 1, 0.1).normalized())),
                 Eigen::Vector3d(0.05, -0.02, 0.08));
}

Rigid3d Perturb(const Rigid3d& T, double angle_deg, const Eigen::Vector3d& dt) {
  return Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(angle_deg * kDeg, Eigen::Vector3d(1, -0.5, 0.3).normalized())),
                 dt) *
         T;
}

// Nearest-neighbour undistortion of a depth image (Brown-Conrady k1 k2 p1 p2 k3, OpenCV order):
// each output pixel takes the depth at its distorted position. Same intrinsics in and out.
cv::Mat UndistortDepthNearest(const cv::Mat& depth, const Intrinsics& K, const std::array<double, 5>& d) {
  cv::Mat out(depth.size(), CV_32FC1, cv::Scalar(0));
  for (int v = 0; v < depth.rows; ++v)
    for (int u = 0; u < depth.cols; ++u) {
      const double x = (u - K.cx) / K.fx, y = (v - K.cy) / K.fy, r2 = x * x + y * y;
      const double radial = 1 + d[0] * r2 + d[1] * r2 * r2 + d[4] * r2 * r2 * r2;
      const double xd = x * radial + 2 * d[2] * x * y + d[3] * (r2 + 2 * x * x);
      const double yd = y * radial + d[2] * (r2 + 2 * y * y) + 2 * d[3] * x * y;
      const int su = int(std::lround(K.fx * xd + K.cx)), sv = int(std::lround(K.fy * yd + K.cy));
      if (su >= 0 && sv >= 0 && su < depth.cols && sv < depth.rows) out.at<float>(v, u) = depth.at<float>(sv, su);
    }
  return out;
}

double RotErrDeg(const Rigid3d& a, const Rigid3d& b) { return (a.Inverse() * b).AngleRad() / kDeg; }
double TransErrM(const Rigid3d& a, const Rigid3d& b) { return (a.translation - b.translation).norm(); }

class IcpSynthetic : public testing::Test {
 protected:
  void SetUp() override {
    K_ = SmallCamera();
    source_depth_ = RenderDepth(Room(), Rigid3d(), K_);  // the source camera is the world frame
    target_depth_ = RenderDepth(Room(), WorldFromTarget(), K_);
    truth_ = WorldFromTarget().Inverse();  // target_from_source
    init_ = Perturb(truth_, 1.0, Eigen::Vector3d(0.012, -0.008, 0.01));
    ASSERT_GT(RotErrDeg(init_, truth_), 0.9);
    ASSERT_GT(TransErrM(init_, truth_), 0.01);
  }
  Intrinsics K_;
  cv::Mat source_depth_, target_depth_;
  Rigid3d truth_, init_;
};

TEST_F(IcpSynthetic, DepthCloudIsExactAndHasOutwardNormals) {
  DepthCloudOptions o;
  o.pixel_stride = 4;
  const RegistrationCloud c = CloudFromDepth(source_depth_, K_, o);
  ASSERT_TRUE(c.has_normals());
  EXPECT_GT(c.size(), 4000u);  // 80 x 60 samples, a few edge pixels lose their normal
  EXPECT_LE(c.size(), 4800u);
  int on_plane = 0, normal_ok = 0;
  for (size_t i = 0; i < c.size(); ++i) {
    // Every point lies on one of the planes; its normal (towards the camera) is minus that plane's n.
    for (const Plane& p : Room()) {
      if (std::abs(p.n.dot(c.points[i]) - p.c) < 1e-5) {
        ++on_plane;
        if (c.normals[i].dot(-p.n) > std::cos(2 * kDeg)) ++normal_ok;
        break;
      }
    }
  }
  EXPECT_EQ(on_plane, int(c.size()));
  EXPECT_GT(normal_ok, int(0.9 * c.size()));  // windows across a crease mix two planes
  // Voxel grid: fewer points, still on the surfaces to within the voxel size.
  const RegistrationCloud v = VoxelDownsample(c, 0.1);
  EXPECT_LT(v.size(), c.size() / 2);
  EXPECT_TRUE(v.has_normals());
  // Bad input.
  EXPECT_THROW(CloudFromDepth(cv::Mat(10, 10, CV_32FC1, cv::Scalar(1)), K_, o), InputError);
  EXPECT_THROW(CloudFromDepth(cv::Mat(K_.height, K_.width, CV_16UC1, cv::Scalar(1)), K_, o), InputError);
}

TEST_F(IcpSynthetic, PointToPlaneRecoversKnownMotion) {
  IcpOptions o;
  o.method = IcpMethod::kPointToPlane;
  o.cloud.pixel_stride = 4;
  const IcpResult r = RefineIcpDepth(source_depth_, K_, target_depth_, K_, init_, o);
  EXPECT_TRUE(r.converged) << r.status;
  EXPECT_LT(TransErrM(r.target_from_source, truth_), 0.001);
  EXPECT_LT(RotErrDeg(r.target_from_source, truth_), 0.05);
  EXPECT_GT(r.fitness, 0.85);
  // Nearest-neighbour distances: samples are 4 px = 3-5 cm apart at 2-4 m on this 262 px camera.
  EXPECT_LT(r.inlier_rmse_m, 0.025);
  EXPECT_GT(r.iterations, 1);
  EXPECT_EQ(InformationRank(r.information), 6);
  EXPECT_LT((r.information - r.information.transpose()).cwiseAbs().maxCoeff(), 1e-6 * r.information.norm());
  std::printf("point-to-plane: %d iterations, %.4f mm, %.5f deg, fitness %.3f\n", r.iterations,
              1e3 * TransErrM(r.target_from_source, truth_), RotErrDeg(r.target_from_source, truth_), r.fitness);
}

TEST_F(IcpSynthetic, GeneralizedIcpRecoversKnownMotion) {
  IcpOptions o;
  o.method = IcpMethod::kGeneralized;
  o.cloud.pixel_stride = 4;
  const IcpResult r = RefineIcpDepth(source_depth_, K_, target_depth_, K_, init_, o);
  EXPECT_TRUE(r.converged) << r.status;
  EXPECT_LT(TransErrM(r.target_from_source, truth_), 0.001);
  EXPECT_LT(RotErrDeg(r.target_from_source, truth_), 0.05);
  EXPECT_GT(r.fitness, 0.85);
  EXPECT_EQ(InformationRank(r.information), 6);
  std::printf("generalized: %d iterations, %.4f mm, %.5f deg, fitness %.3f\n", r.iterations,
              1e3 * TransErrM(r.target_from_source, truth_), RotErrDeg(r.target_from_source, truth_), r.fitness);
}

TEST_F(IcpSynthetic, PointToPointRegistersANoisyCopyOfTheSameView) {
  // Seed 001 scenario (a), stationary sensor: the same view with 1 mm depth noise. (On two
  // different views of planes, point-to-point only slides slowly: samples 3-5 cm apart do not
  // pin the tangential motion; point-to-plane and GICP above are the methods for that.)
  cv::Mat noisy = source_depth_.clone();
  std::mt19937_64 rng(5);
  std::normal_distribution<float> noise(0.f, 0.001f);
  for (int v = 0; v < noisy.rows; ++v)
    for (int u = 0; u < noisy.cols; ++u) noisy.at<float>(v, u) += noise(rng);
  IcpOptions o;
  o.method = IcpMethod::kPointToPoint;
  o.cloud.pixel_stride = 4;
  // A small offset: at 3 m, 0.25 deg and 4 mm move points ~1.5 cm, under half the sample spacing.
  const Rigid3d init = Perturb(Rigid3d(), 0.25, Eigen::Vector3d(0.003, -0.002, 0.002));
  const IcpResult r = RefineIcpDepth(noisy, K_, source_depth_, K_, init, o);
  EXPECT_TRUE(r.converged) << r.status;
  EXPECT_LT(r.target_from_source.translation.norm(), 0.001);
  EXPECT_LT(r.target_from_source.AngleRad() / kDeg, 0.05);
  EXPECT_GT(r.fitness, 0.99);
  EXPECT_NEAR(r.inlier_rmse_m, 0.001, 0.0005);  // the depth noise (mostly along the rays)
  std::printf("point-to-point (same view): %d iterations, %.4f mm, %.5f deg\n", r.iterations,
              1e3 * r.target_from_source.translation.norm(), r.target_from_source.AngleRad() / kDeg);
}

TEST_F(IcpSynthetic, SinglePlaneInformationHasRankThree) {
  const std::vector<Plane> wall = {{Eigen::Vector3d(0.1, 0, 1).normalized(), 2.0}};
  const cv::Mat s = RenderDepth(wall, Rigid3d(), K_), t = RenderDepth(wall, WorldFromTarget(), K_);
  IcpOptions o;
  o.cloud.pixel_stride = 8;
  const IcpResult r = RefineIcpDepth(s, K_, t, K_, truth_, o);
  EXPECT_EQ(InformationRank(r.information, 1e-6), 3);
  // The plane itself is matched: the distance along its normal is right.
  const Eigen::Vector3d n = wall[0].n;
  const Eigen::Vector3d p = Eigen::Vector3d(0.1, 0.1, 2.0);
  EXPECT_NEAR(n.dot((r.target_from_source * p) - (truth_ * p)), 0.0, 1e-3);
}

TEST_F(IcpSynthetic, MetascanRegistersAgainstTheUnionOfRegisteredClouds) {
  // Frames 0 (world), 1 (WorldFromTarget) and 2 further along; 0 and 1 registered (true poses).
  const Rigid3d world_from_1 = WorldFromTarget();
  const Rigid3d world_from_2 =
      Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(-4.0 * kDeg, Eigen::Vector3d(0.1, 1, -0.2).normalized())),
              Eigen::Vector3d(0.1, 0.0, 0.15));
  DepthCloudOptions co;
  co.pixel_stride = 4;
  const RegistrationCloud c0 = CloudFromDepth(source_depth_, K_, co);
  const RegistrationCloud c1 = TransformCloud(CloudFromDepth(target_depth_, K_, co), world_from_1);
  const RegistrationCloud c2 = CloudFromDepth(RenderDepth(Room(), world_from_2, K_), K_, co);
  IcpOptions o;
  o.cloud.voxel_size_m = 0.02;
  const Rigid3d init = Perturb(world_from_2, 1.0, Eigen::Vector3d(-0.01, 0.01, 0.012));
  const IcpResult r = RefineIcpMetascan(c2, {c0, c1}, init, o);
  EXPECT_TRUE(r.converged) << r.status;
  EXPECT_LT(TransErrM(r.target_from_source, world_from_2), 0.002);
  EXPECT_LT(RotErrDeg(r.target_from_source, world_from_2), 0.1);
  EXPECT_LT(r.num_target_points, int(c0.size() + c1.size()));  // the union was voxel-filtered
}

TEST(IcpSparse, Slam6dScenariosOnSparsePointSets) {
  // Seed 001: ~300 3-D feature points per image. (a) a noisy copy registers to the identity,
  // (b) a known motion is recovered.
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-1, 1);
  std::normal_distribution<double> noise(0, 0.002);
  RegistrationCloud a;
  for (int i = 0; i < 300; ++i) a.points.push_back({1.5 * u(rng), 1.0 * u(rng), 3.0 + u(rng)});
  IcpOptions o;
  o.method = IcpMethod::kPointToPoint;
  o.max_correspondence_distance_m = 0.15;
  RegistrationCloud noisy = a;
  for (auto& p : noisy.points) p += Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
  IcpResult r = RefineIcp(a, noisy, Rigid3d(), o);
  EXPECT_LT(r.target_from_source.translation.norm(), 0.001);
  EXPECT_LT(r.target_from_source.AngleRad() / kDeg, 0.05);
  EXPECT_GT(r.fitness, 0.99);
  const Rigid3d motion(Eigen::Quaterniond(Eigen::AngleAxisd(2.0 * kDeg, Eigen::Vector3d(0, 1, 0))),
                       Eigen::Vector3d(0.03, 0.0, -0.02));
  const RegistrationCloud b = TransformCloud(a, motion);
  r = RefineIcp(a, b, Rigid3d(), o);
  EXPECT_TRUE(r.converged) << r.status;
  EXPECT_LT(TransErrM(r.target_from_source, motion), 1e-4);
  EXPECT_LT(RotErrDeg(r.target_from_source, motion), 0.01);
  // Point-to-plane on a cloud without normals estimates them (10 neighbours) and still works.
  o.method = IcpMethod::kPointToPlane;
  r = RefineIcp(a, b, Rigid3d(), o);
  EXPECT_GT(r.num_target_points, 250);
  EXPECT_LT(TransErrM(r.target_from_source, motion), 0.01);
  // Too few points: a status, not a crash.
  RegistrationCloud tiny;
  tiny.points = {{0, 0, 1}, {1, 0, 1}, {0, 1, 1}};
  r = RefineIcp(tiny, tiny, Rigid3d(), o);
  EXPECT_FALSE(r.converged);
  EXPECT_EQ(r.status, "too_few_points");
}

TEST(IcpOptionsTest, CheckNamesKeys) {
  IcpOptions o;
  o.max_correspondence_distance_m = -1;
  try {
    o.Check();
    FAIL() << "no error";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "icp.max_correspondence_distance_m");
  }
  o = {};
  o.cloud.pixel_stride = 0;
  EXPECT_THROW(o.Check(), ConfigError);
  ReadOptions(YAML::Load("{method: generalized}"), "icp", "test.yaml", &o);
  EXPECT_EQ(o.method, IcpMethod::kGeneralized);
  EXPECT_THROW(ReadOptions(YAML::Load("{method: ndt}"), "icp", "test.yaml", &o), ConfigError);
}

TEST(IcpRealData, TumDeskConsecutiveFramesAgreeWithGroundTruth) {
  const std::string dir = std::string(RECON_SHARED_DATA) + "/tum_fr1_desk_9frames";
  std::ifstream assoc(dir + "/associations.txt");
  if (!assoc) GTEST_SKIP() << "SKIPPED: ../shared/data not found (" << dir << ")";
  std::vector<std::pair<double, std::string>> depth;
  std::string line;
  while (std::getline(assoc, line)) {
    std::istringstream ls(line);
    double trgb, tdepth;
    std::string prgb, pdepth;
    if (ls >> trgb >> prgb >> tdepth >> pdepth) depth.emplace_back(trgb, dir + "/" + pdepth);
  }
  ASSERT_GE(depth.size(), 3u);
  const auto gt = ReadTumTrajectory(dir + "/groundtruth.txt");
  auto pose_at = [&](double t) {
    size_t best = 0;
    for (size_t k = 1; k < gt.size(); ++k)
      if (std::abs(gt[k].timestamp_s - t) < std::abs(gt[best].timestamp_s - t)) best = k;
    EXPECT_LT(std::abs(gt[best].timestamp_s - t), 0.01);
    return gt[best].world_from_cam;
  };
  Intrinsics K;  // freiburg1
  K.fx = 517.3;
  K.fy = 516.5;
  K.cx = 318.6;
  K.cy = 255.3;
  auto load = [&](const std::string& p) {
    cv::Mat raw = cv::imread(p, cv::IMREAD_ANYDEPTH);
    EXPECT_EQ(raw.type(), CV_16UC1) << p;
    cv::Mat m;
    raw.convertTo(m, CV_32FC1, 1.0 / 5000.0);
    return UndistortDepthNearest(m, K, {0.2624, -0.9531, -0.0054, 0.0026, 1.1633});
  };
  const cv::Mat d0 = load(depth[0].second), d2 = load(depth[2].second);
  // Ground truth at the colour stamps: the registered depth agrees with them better than with
  // its own stamps (0.44 vs 0.73 deg error for frames 0 -> 2).
  const Rigid3d truth = pose_at(depth[2].first).Inverse() * pose_at(depth[0].first);  // target 2 from source 0
  IcpOptions o;
  o.cloud.pixel_stride = 4;
  o.max_correspondence_distance_m = 0.05;
  const IcpResult r = RefineIcpDepth(d0, K, d2, K, Rigid3d(), o);
  const double t_motion = truth.translation.norm(), r_motion = truth.AngleRad() / kDeg;
  const double t_err = TransErrM(r.target_from_source, truth), r_err = RotErrDeg(r.target_from_source, truth);
  std::printf("TUM desk 0->2: motion %.1f mm %.2f deg; ICP error %.1f mm %.3f deg, fitness %.3f, %d iterations (%s)\n",
              1e3 * t_motion, r_motion, 1e3 * t_err, r_err, r.fitness, r.iterations, r.status.c_str());
  // Started at the identity. On these frames the ICP optimum differs from the motion-capture
  // relative pose by ~20 % of the rotation even when ICP starts at the ground truth (checked for
  // all methods; depth/colour/mocap timing at ~33 deg/s), so the bounds guard gross failures.
  EXPECT_TRUE(r.converged) << r.status;
  EXPECT_GT(r.fitness, 0.9);
  EXPECT_LT(t_err, 0.012);
  EXPECT_LT(r_err, 0.8);
  EXPECT_LT(t_err, 0.5 * t_motion);
  EXPECT_LT(r_err, 0.4 * r_motion);
}

}  // namespace
}  // namespace recon
