// The memory budget (pipeline/core/memory_budget.h) and the readers' checks against it: the
// default from the machine's memory, the error's wording, and the decoders (PNG, JPEG, 16-bit
// PNG depth) and the laser cloud reader refusing before they allocate.
#include <gtest/gtest.h>

#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <thread>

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

uint64_t g_held_for_test = 0;

// A stage's own budget (stages.<stage>.memory_budget_mb) replaces the job's on the thread that
// installed it and names its own key; process-wide, on threads that have none; removed after.
TEST(MemoryBudget, AStageBudgetReplacesTheJobsWhileItIsInstalled) {
  const BudgetScope scope(10 << 20);
  auto message = [](uint64_t bytes) {
    try {
      RequireMemory(bytes, "the test structure");
    } catch (const MemoryBudgetError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  {
    const ScopedStageMemoryBudget stage({2 << 20, "stages.fuse_map.memory_budget_mb"});
    EXPECT_EQ(MemoryBudgetBytes(), 2u << 20);
    const std::string m = message(3 << 20);
    for (const char* w : {"the budget is 2.0 MB",
                          "(stages.fuse_map.memory_budget_mb; raise it with --set "
                          "stages.fuse_map.memory_budget_mb=N, in MB)"})
      EXPECT_NE(m.find(w), std::string::npos) << w << " in: " << m;
    EXPECT_EQ(m.find("job.memory_budget_mb"), std::string::npos) << m;
    uint64_t other_thread = 0;
    std::thread([&] { other_thread = MemoryBudgetBytes(); }).join();
    EXPECT_EQ(other_thread, 10u << 20) << "not process-wide: another thread keeps the job's";
    {
      const ScopedStageMemoryBudget larger({64 << 20, "stages.extract_frames.memory_budget_mb"}, true);
      EXPECT_EQ(message(30 << 20), "") << "a stage budget may be larger than the job's";
      std::thread([&] { other_thread = MemoryBudgetBytes(); }).join();
      EXPECT_EQ(other_thread, 64u << 20) << "process-wide: every thread without one of its own";
    }
    EXPECT_EQ(MemoryBudgetBytes(), 2u << 20) << "the outer one is back";
  }
  EXPECT_EQ(MemoryBudgetBytes(), 10u << 20);
  std::thread([&] { EXPECT_EQ(MemoryBudgetBytes(), 10u << 20); }).join();
  EXPECT_NE(message(11 << 20).find("(job.memory_budget_mb; raise it"), std::string::npos);
}

// What a cache holds (its probe) counts against the budget and is named in the error.
TEST(MemoryBudget, HeldMemoryOfTheProbeCountsAgainstTheBudget) {
  const BudgetScope scope(10 << 20);
  g_held_for_test = 6 << 20;
  SetHeldMemoryProbe(
      +[]() -> uint64_t { return g_held_for_test; }, "the test cache (test.key)");
  EXPECT_NO_THROW(RequireMemory(4 << 20, "four MB"));
  try {
    RequireMemory((4 << 20) + 1, "just over four MB");
    ADD_FAILURE() << "no error";
  } catch (const MemoryBudgetError& e) {
    EXPECT_NE(std::string(e.what()).find("with 6.0 MB held by the test cache (test.key), the budget is 10.0 MB"),
              std::string::npos)
        << e.what();
  }
  SetHeldMemoryProbe(nullptr, nullptr);
  EXPECT_NO_THROW(RequireMemory(9 << 20, "nine MB without the probe"));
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
