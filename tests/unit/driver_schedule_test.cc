// ScheduleSessions (driver/job_runner.h): how one thread budget is split over sessions run side by side.
#include <gtest/gtest.h>

#include <numeric>

#include "pipeline/driver/job_runner.h"

namespace recon {
namespace {

TEST(ScheduleSessions, AutoRunsAsManyAsThreadsAndSessionsAllow) {
  const SessionSchedule a = ScheduleSessions(4, 2, 0);
  EXPECT_EQ(a.at_once, 2);
  EXPECT_EQ(a.threads, (std::vector<int>{1, 1}));
  const SessionSchedule b = ScheduleSessions(2, 8, 0);  // fewer sessions than threads: the rest split over them
  EXPECT_EQ(b.at_once, 2);
  EXPECT_EQ(b.threads, (std::vector<int>{4, 4}));
  const SessionSchedule c = ScheduleSessions(1, 8, 0);
  EXPECT_EQ(c.at_once, 1);
  EXPECT_EQ(c.threads, (std::vector<int>{8}));
}

TEST(ScheduleSessions, ExplicitCountSharesTheBudgetAndNeverGoesBelowOneThread) {
  const SessionSchedule a = ScheduleSessions(10, 7, 3);
  EXPECT_EQ(a.at_once, 3);
  EXPECT_EQ(a.threads, (std::vector<int>{3, 2, 2}));
  EXPECT_EQ(std::accumulate(a.threads.begin(), a.threads.end(), 0), 7);
  EXPECT_EQ(ScheduleSessions(5, 8, 1).threads, (std::vector<int>{8}));  // one after another, all threads each
  const SessionSchedule b = ScheduleSessions(6, 2, 4);                  // more at once than threads
  EXPECT_EQ(b.at_once, 4);
  EXPECT_EQ(b.threads, (std::vector<int>{1, 1, 1, 1}));
  EXPECT_EQ(ScheduleSessions(3, 2, 9).at_once, 3);  // never more than the sessions
}

}  // namespace
}  // namespace recon
