// Kill trials in the suite: a small job killed with SIGKILL at 10 seeded random moments and
// resumed; every resume must give the uninterrupted run's workspace (timing fields aside) and
// leave no temporary file. The trials are benchmarks/reliability/kill_trials.sh (50 of them
// there), run here with 10, so both check the same way.
#include <gtest/gtest.h>

#include <string>

#include "tests/support/test_support.h"

namespace recon {
namespace {

TEST(KillTrials, TenKillsResumeToTheSameWorkspace) {
  RECON_REQUIRE_DATASET(data, "tum_fr1_desk_9frames");
  std::string out;
  const int rc =
      testing::RunCommand(std::string("bash ") + RECON_SOURCE_DIR + "/benchmarks/reliability/kill_trials.sh " +
                              RECON_BIN_DIR + "/.. 10 7 align_pairs",
                          &out);
  EXPECT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("survived 10/10"), std::string::npos) << out;
}

}  // namespace
}  // namespace recon
