#include "pipeline/eval/plots.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "pipeline/core/error.h"

namespace recon {
namespace {

std::string TempPath(const std::string& name) {
  return testing::TempDir() + "/eval_plots_" + std::to_string(getpid()) + "_" + name;
}

bool HasPngSignature(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  char sig[8] = {};
  in.read(sig, 8);
  return in && std::string(sig, 8) == std::string("\x89PNG\r\n\x1a\n", 8);
}

// A loop on the x-z plane (y almost constant), estimate slightly off.
void Loop(std::vector<Eigen::Vector3d>* gt, std::vector<Eigen::Vector3d>* est) {
  for (int k = 0; k < 100; ++k) {
    const double a = 2 * M_PI * k / 100;
    gt->push_back({2.0 * std::cos(a), 0.01 * std::sin(3 * a), 1.0 * std::sin(a)});
    est->push_back(gt->back() + Eigen::Vector3d(0.05 * std::sin(a), 0.0, 0.03 * k / 100.0));
  }
}

TEST(Plots, TopViewUsesTheTwoAxesWithLargestExtent) {
  std::vector<Eigen::Vector3d> gt, est;
  Loop(&gt, &est);
  EXPECT_EQ(TopViewAxes(gt, est), (std::pair<int, int>{0, 2}));  // x-z: y barely varies
  std::vector<Eigen::Vector3d> xy = {{0, 0, 0}, {1, 2, 0.1}};
  EXPECT_EQ(TopViewAxes(xy, {}), (std::pair<int, int>{0, 1}));
  std::vector<Eigen::Vector3d> yz = {{0, 0, 0}, {0.01, 2, 1}};
  EXPECT_EQ(TopViewAxes(yz, {}), (std::pair<int, int>{1, 2}));
}

TEST(Plots, WritesValidPngsOfTheStatedSize) {
  std::vector<Eigen::Vector3d> gt, est;
  Loop(&gt, &est);
  PlotOptions o;
  o.width_px = 640;
  o.height_px = 480;
  o.title = "synthetic loop";
  const std::string top = TempPath("top.png"), err = TempPath("err.png");
  WriteTrajectoryTopViewPng(top, gt, est, o);
  ASSERT_TRUE(HasPngSignature(top));
  const cv::Mat img = cv::imread(top, cv::IMREAD_COLOR);
  ASSERT_FALSE(img.empty());
  EXPECT_EQ(img.cols, 640);
  EXPECT_EQ(img.rows, 480);
  // Something was drawn in both line colours: black (ground truth) and blue (estimate, BGR 200 90 20).
  int dark = 0, blue = 0;
  for (int v = 0; v < img.rows; ++v)
    for (int u = 0; u < img.cols; ++u) {
      const cv::Vec3b p = img.at<cv::Vec3b>(v, u);
      if (p[0] < 40 && p[1] < 40 && p[2] < 40) ++dark;
      if (p[0] > 150 && p[1] < 130 && p[2] < 80) ++blue;
    }
  EXPECT_GT(dark, 1000);
  EXPECT_GT(blue, 500);

  std::vector<double> t, e;
  for (int k = 0; k < 100; ++k) {
    t.push_back(1305031449.0 + 0.033 * k);
    e.push_back(0.01 + 0.001 * k);
  }
  WriteErrorOverTimePng(err, t, e, o);
  ASSERT_TRUE(HasPngSignature(err));
  const cv::Mat img2 = cv::imread(err, cv::IMREAD_COLOR);
  EXPECT_EQ(img2.cols, 640);
  EXPECT_EQ(img2.rows, 480);
  // No temp files left next to the outputs.
  EXPECT_FALSE(std::ifstream(top + ".tmp"));
  std::remove(top.c_str());
  std::remove(err.c_str());
}

TEST(Plots, AtePlotsFromAnEvaluation) {
  std::vector<StampedPose> gt, est;
  std::vector<Eigen::Vector3d> g, e;
  Loop(&g, &e);
  for (size_t k = 0; k < g.size(); ++k) {
    StampedPose a, b;
    a.timestamp_s = b.timestamp_s = 0.1 * k;
    a.world_from_cam.translation = g[k];
    b.world_from_cam.translation = e[k];
    gt.push_back(a);
    est.push_back(b);
  }
  const TrajectoryEvaluation ev = EvaluateTrajectory(est, gt);
  const std::string top = TempPath("ate_top.png"), err = TempPath("ate_err.png");
  WriteAtePlots(ev.ate, top, err);
  EXPECT_TRUE(HasPngSignature(top));
  EXPECT_TRUE(HasPngSignature(err));
  EXPECT_EQ(cv::imread(top).cols, PlotOptions().width_px);
  std::remove(top.c_str());
  std::remove(err.c_str());
}

TEST(Plots, BadInputThrows) {
  EXPECT_THROW(WriteTrajectoryTopViewPng(TempPath("x.png"), {}, {}), InputError);
  EXPECT_THROW(WriteErrorOverTimePng(TempPath("x.png"), {1, 2}, {1}), InputError);
  PlotOptions o;
  o.width_px = 10;
  EXPECT_THROW(WriteTrajectoryTopViewPng(TempPath("x.png"), {{0, 0, 0}}, {}, o), ConfigError);
  // A failed write is not bad input: OutputError, exit 1.
  EXPECT_THROW(WriteTrajectoryTopViewPng("/nonexistent_dir/x.png", {{0, 0, 0}, {1, 1, 1}}, {}), OutputError);
}

}  // namespace
}  // namespace recon
