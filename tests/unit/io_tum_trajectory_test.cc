#include "pipeline/io/tum_trajectory.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <random>

#include "pipeline/core/error.h"

namespace recon {
namespace {

std::string TempPath(const std::string& name) {
  return testing::TempDir() + "/io_tum_" + std::to_string(getpid()) + "_" + name;
}

void WriteText(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

TEST(TumTrajectory, ReadsQuaternionInXyzwOrderAndNormalises) {
  const std::string path = TempPath("order.txt");
  // Quaternion (x, y, z, w) = (0, 0, 2, 0) un-normalised: a 180 degree turn about z.
  WriteText(path, "# comment\n\n  # indented comment\n1.5 1 2 3 0 0 2 0\n2.5 -1 0.5 0 0.1 0.2 0.3 0.9\n");
  const auto poses = ReadTumTrajectory(path);
  ASSERT_EQ(poses.size(), 2u);
  EXPECT_DOUBLE_EQ(poses[0].timestamp_s, 1.5);
  EXPECT_EQ(poses[0].world_from_cam.translation, Eigen::Vector3d(1, 2, 3));
  EXPECT_NEAR(poses[0].world_from_cam.rotation.z(), 1.0, 1e-15);
  EXPECT_NEAR(poses[0].world_from_cam.rotation.w(), 0.0, 1e-15);
  // (1, 0, 0) turned 180 degrees about z is (-1, 0, 0).
  EXPECT_TRUE((poses[0].world_from_cam.R() * Eigen::Vector3d::UnitX()).isApprox(-Eigen::Vector3d::UnitX(), 1e-12));
  const double n = std::sqrt(0.01 + 0.04 + 0.09 + 0.81);
  EXPECT_NEAR(poses[1].world_from_cam.rotation.x(), 0.1 / n, 1e-15);
  EXPECT_NEAR(poses[1].world_from_cam.rotation.y(), 0.2 / n, 1e-15);
  EXPECT_NEAR(poses[1].world_from_cam.rotation.z(), 0.3 / n, 1e-15);
  EXPECT_NEAR(poses[1].world_from_cam.rotation.w(), 0.9 / n, 1e-15);
  std::remove(path.c_str());
}

TEST(TumTrajectory, RoundTripKeepsOrderAndValues) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> g(0, 1);
  std::vector<StampedPose> poses;
  for (int k = 0; k < 50; ++k) {
    StampedPose sp;
    sp.timestamp_s = 1305031449.7996 + 0.033333 * k;
    Eigen::Quaterniond q(g(rng), g(rng), g(rng), g(rng));
    if (k == 3) q = Eigen::Quaterniond(-0.5, 0.5, -0.5, 0.5);  // negative w is kept as written
    sp.world_from_cam = Rigid3d(q, Eigen::Vector3d(1000 * g(rng), g(rng), 1e-3 * g(rng)));
    poses.push_back(sp);
  }
  const std::string path = TempPath("roundtrip.txt");
  WriteTumTrajectory(path, poses, "estimated by test\nsecond line");
  const auto back = ReadTumTrajectory(path);
  ASSERT_EQ(back.size(), poses.size());
  for (size_t k = 0; k < poses.size(); ++k) {
    EXPECT_NEAR(back[k].timestamp_s, poses[k].timestamp_s, 5e-7);
    EXPECT_LT((back[k].world_from_cam.translation - poses[k].world_from_cam.translation).cwiseAbs().maxCoeff(), 1e-9);
    EXPECT_LT(
        (back[k].world_from_cam.rotation.coeffs() - poses[k].world_from_cam.rotation.coeffs()).cwiseAbs().maxCoeff(),
        1e-11);
  }
  EXPECT_LT(back[3].world_from_cam.rotation.w(), 0);
  // Header lines are comments; the column line comes last, then the data in "t tx ty tz qx qy qz qw" order.
  std::ifstream in(path);
  std::string l1, l2, l3, l4;
  std::getline(in, l1);
  std::getline(in, l2);
  std::getline(in, l3);
  std::getline(in, l4);
  EXPECT_EQ(l1, "# estimated by test");
  EXPECT_EQ(l2, "# second line");
  EXPECT_EQ(l3, "# timestamp tx ty tz qx qy qz qw");
  double v[8];
  ASSERT_EQ(
      std::sscanf(l4.c_str(), "%lf %lf %lf %lf %lf %lf %lf %lf", v, v + 1, v + 2, v + 3, v + 4, v + 5, v + 6, v + 7),
      8);
  EXPECT_NEAR(v[4], poses[0].world_from_cam.rotation.x(), 1e-12);
  EXPECT_NEAR(v[7], poses[0].world_from_cam.rotation.w(), 1e-12);
  std::remove(path.c_str());
}

TEST(TumTrajectory, MalformedLinesNameTheLine) {
  const std::string path = TempPath("bad.txt");
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"# ok\n1 0 0 0 0 0 0 1\n2 0 0 0 0 0 1\n", "line 3: 7 values"},
      {"1 0 0 0 0 0 0 1 9\n", "line 1: more than 8 values"},
      {"1 0 0 x 0 0 0 1\n", "line 1: not a number"},
      {"\n\n1 0 0 0 0 0 0 0\n", "line 3: quaternion has zero norm"},
      {"1 0 0 nan 0 0 0 1\n", "line 1: value 4 is not finite"},
  };
  for (const auto& [text, expected] : cases) {
    WriteText(path, text);
    try {
      ReadTumTrajectory(path);
      ADD_FAILURE() << "no error for: " << text;
    } catch (const InputError& e) {
      EXPECT_EQ(e.path(), path);
      EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
    }
  }
  std::remove(path.c_str());
  EXPECT_THROW(ReadTumTrajectory(TempPath("missing.txt")), InputError);
}

TEST(TumTrajectory, ReadsRealTumGroundTruth) {
  const std::string path = std::string(RECON_SHARED_DATA) + "/tum_fr1_desk_9frames/groundtruth.txt";
  if (!std::ifstream(path)) GTEST_SKIP() << "SKIPPED: ../shared/data not found (" << path << ")";
  const auto poses = ReadTumTrajectory(path);
  ASSERT_EQ(poses.size(), 2335u);  // README: unmodified original, 2335 poses
  EXPECT_DOUBLE_EQ(poses[0].timestamp_s, 1305031449.7996);
  EXPECT_TRUE(poses[0].world_from_cam.translation.isApprox(Eigen::Vector3d(1.2334, -0.0113, 1.6941), 1e-12));
  const Eigen::Quaterniond q(-0.3879, 0.7907, 0.4393, -0.1770);  // file: qx qy qz qw = 0.7907 0.4393 -0.1770 -0.3879
  EXPECT_TRUE(poses[0].world_from_cam.rotation.coeffs().isApprox(q.normalized().coeffs(), 1e-12));
  EXPECT_NEAR(poses.back().timestamp_s, 1305031473.1991, 1e-6);
}

}  // namespace
}  // namespace recon
