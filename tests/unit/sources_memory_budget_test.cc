// The memory budget (pipeline/core/memory_budget.h) and the readers' checks against it: the
// default from the machine's memory, the error's wording, and the decoders (PNG, JPEG, 16-bit
// PNG depth) and the laser cloud reader refusing before they allocate.
#include <gtest/gtest.h>

#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "pipeline/core/memory_budget.h"
#include "pipeline/io/color_image.h"
#include "pipeline/sources/laser_scan.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

// Restores the default budget when a test ends.
struct BudgetScope {
  explicit BudgetScope(uint64_t bytes) { SetMemoryBudget(bytes); }
  ~BudgetScope() { SetMemoryBudget(0); }
};

uint64_t MemTotalFromProc() {
  std::ifstream in("/proc/meminfo");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("MemTotal:", 0) == 0) return std::stoull(line.substr(9)) * 1024;
  return 0;
}

TEST(MemoryBudget, DefaultIsAStatedShareOfThisMachinesMemory) {
  const uint64_t total = MemTotalFromProc();
  ASSERT_GT(total, 0u);
  const uint64_t physical = PhysicalMemoryBytes();
  EXPECT_GT(physical, 0u);
  EXPECT_LE(physical, total);  // the cgroup limit when it is smaller
  EXPECT_EQ(MemoryBudgetFromMb(0), physical / 100 * kDefaultBudgetPercent);
  EXPECT_EQ(MemoryBudgetFromMb(3), uint64_t(3) << 20);
  SetMemoryBudget(0);
  EXPECT_EQ(MemoryBudgetBytes(), MemoryBudgetFromMb(0));
}

TEST(MemoryBudget, RefusesAnEstimateAboveTheBudgetNamingItAndTheKey) {
  const BudgetScope scope(10 << 20);
  ResetLargestMemoryEstimate();
  EXPECT_NO_THROW(RequireMemory(10 << 20, "exactly the budget"));
  try {
    RequireMemory((10 << 20) + 1, "the test structure");
    FAIL() << "no error";
  } catch (const MemoryBudgetError& e) {
    const std::string m = e.what();
    EXPECT_EQ(e.exit_code(), kExitStageFailed);
    for (const char* w : {"the test structure", "10.0 MB", "job.memory_budget_mb", "--memory-budget-mb"})
      EXPECT_NE(m.find(w), std::string::npos) << w << " in: " << m;
  }
  EXPECT_EQ(LargestMemoryEstimate().bytes, (10u << 20) + 1);
  EXPECT_EQ(LargestMemoryEstimate().what, "the test structure");
}

TEST(MemoryBudget, ImageDecodersCheckTheHeaderSizeFirst) {
  testing::TempDir d;
  cv::Mat img(480, 640, CV_8UC3, cv::Scalar(10, 200, 30));
  cv::Mat depth(480, 640, CV_16UC1, cv::Scalar(1000));
  ASSERT_TRUE(cv::imwrite(d / "c.png", img));
  ASSERT_TRUE(cv::imwrite(d / "c.jpg", img));
  ASSERT_TRUE(cv::imwrite(d / "d.png", depth));
  {
    // 640 x 480 x 3 = 0.88 MB decoded: refused under 0.5 MB, read under 2 MB.
    const BudgetScope scope(1 << 19);
    for (const char* f : {"c.png", "c.jpg"}) {
      try {
        ReadColorImage(d / f);
        FAIL() << f << " decoded under a 0.5 MB budget";
      } catch (const MemoryBudgetError& e) {
        EXPECT_NE(std::string(e.what()).find(d / f), std::string::npos) << e.what();
        EXPECT_NE(std::string(e.what()).find("307200 pixels x 3 bytes"), std::string::npos) << e.what();
      }
    }
    EXPECT_THROW(ReadDepthPng16(d / "d.png"), MemoryBudgetError);  // 0.59 MB
  }
  const BudgetScope scope(2 << 20);
  EXPECT_EQ(ReadColorImage(d / "c.png").cols, 640);
  EXPECT_EQ(ReadColorImage(d / "c.jpg").rows, 480);
  EXPECT_EQ(ReadDepthPng16(d / "d.png").at<uint16_t>(0, 0), 1000);
}

TEST(MemoryBudget, LaserCloudIsCheckedFromItsFileSize) {
  testing::TempDir d;
  std::ostringstream text;
  for (int i = 0; i < 50000; ++i) text << i * 0.001 << " " << 1.5 << " " << -0.25 << "\n";  // ~0.9 MB
  testing::WriteText(d / "cloud.xyz", text.str());
  {
    const BudgetScope scope(1 << 20);
    EXPECT_THROW(ReadLaserScan(d / "cloud.xyz"), MemoryBudgetError);
  }
  const BudgetScope scope(8 << 20);
  EXPECT_EQ(ReadLaserScan(d / "cloud.xyz").size(), 50000u);
}

}  // namespace
}  // namespace recon
