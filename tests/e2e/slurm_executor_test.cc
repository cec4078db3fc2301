// `recon run --executor slurm` on a real one-node Slurm cluster (scripts/slurm: slurmctld, slurmd
// and munged on localhost, no systemd, no cgroups). The packages are installed when missing (as
// root); where they cannot be, or the daemons do not start, the tests skip saying why. Daemons this
// test started are stopped by their pid files at the end.
//
// A two-session synthetic job runs locally, then through Slurm with session s2 made to fail (a
// file where its source folder must be rendered): s1 completes while s2's failure is reported with
// its exit code and log, a second submission after the fix runs s2 only, and every artifact is
// byte-identical to the local run (benchmarks/refactor/compare_workspaces.sh masks timings). The
// outputs are checked, not only the job states (a task can end COMPLETED 0:0 without running).
#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/file.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <cstdlib>
#include <filesystem>
#include <sstream>
#include <thread>

#include "pipeline/io/file_util.h"
#include "pipeline/stage/stage_table.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

// Stages submitted for an RGB-D session: all but calibrate_extrinsics (camera_lidar sessions only).
const int kRgbdStages = static_cast<int>(StageTable().size()) - 1;

const std::string kScripts = std::string(RECON_SOURCE_DIR) + "/scripts/slurm";

double Now() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

int CountOf(const std::string& text, const std::string& what) {
  int n = 0;
  for (size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

// The line of `recon status` output for the stage in the session's block.
std::string StatusLine(const std::string& status, const std::string& session, const std::string& stage) {
  std::istringstream in(status);
  bool in_session = false;
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("session ", 0) == 0) in_session = line.rfind("session " + session + " ", 0) == 0;
    std::istringstream f(line);
    std::string first;
    f >> first;
    if (in_session && first == stage) return line;
  }
  return "";
}

class SlurmExecutor : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    // ctest runs each test in its own process, maybe at once: one at a time owns the cluster.
    lock_fd_ = open("/tmp/recon-slurm-test.lock", O_CREAT | O_RDWR, 0666);
    if (lock_fd_ >= 0) flock(lock_fd_, LOCK_EX);
    setenv("SLURM_CONF", (kScripts + "/slurm.conf").c_str(), 1);  // the recon commands' sbatch, squeue, ...
    std::string out;
    if (testing::RunCommand(kScripts + "/slurm_ci.sh install", &out) != 0) {
      skip_ = "SKIPPED: Slurm is not installed and cannot be installed here: " + out;
      return;
    }
    started_ = testing::RunCommand(kScripts + "/slurm_ci.sh status | grep -q 'slurmctld: running'", &out) != 0;
    if (testing::RunCommand(kScripts + "/slurm_ci.sh start", &out) != 0)
      skip_ = "SKIPPED: the one-node Slurm cluster did not start (see /tmp/slurm_state/*.log): " + out;
  }
  static void TearDownTestSuite() {
    std::string out;
    if (started_) testing::RunCommand(kScripts + "/slurm_ci.sh stop", &out);
    if (lock_fd_ >= 0) close(lock_fd_);  // releases the lock
  }
  void SetUp() override {
    if (!skip_.empty()) GTEST_SKIP() << skip_;
  }
  // Polls squeue until none of this cluster's jobs is left (the cluster runs only this test's).
  static void WaitUntilIdle(double timeout_s = 300) {
    const double t0 = Now();
    std::string out;
    while (Now() - t0 < timeout_s) {
      if (testing::RunCommand("squeue -h", &out) == 0 && out.find_first_not_of(" \n") == std::string::npos) return;
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
    }
    ADD_FAILURE() << "jobs still queued after " << timeout_s << " s:\n" << out;
  }
  static inline std::string skip_;
  static inline bool started_ = false;
  static inline int lock_fd_ = -1;
};

// s2's rendered source goes to blocked/src: a file named `blocked` makes its extract_frames fail.
std::string WriteTwoSessionJob(const testing::TempDir& d) {
  const std::string job = d / "job.yaml";
  testing::WriteText(
      job,
      "schema_version: 1\njob: {workspace: ws, threads: 1}\nsessions:\n"
      "  - {name: s1, source: synthetic, synthetic: {preset: middle, trajectory: trail, num_frames: 4}}\n"
      "  - {name: s2, source: synthetic, path: blocked/src,\n"
      "     synthetic: {preset: near, trajectory: trail, num_frames: 4, seed: 7}}\n"
      "stages:\n  fuse_map: {preview: false}\n");
  return job;
}

std::string Manifests(const std::string& session_dir) {
  std::string all;
  for (const StageIdentity& s : StageTable()) all += testing::ReadText(session_dir + "/" + s.folder + "/manifest.yaml");
  return all;
}

TEST_F(SlurmExecutor, AFailedSessionIsReportedTheOtherCompletesAndTheResubmitRunsOnlyItByteIdenticalToLocal) {
  testing::TempDir d;
  const std::string job = WriteTwoSessionJob(d);
  std::string out;
  double t0 = Now();
  ASSERT_EQ(testing::RunRecon("run " + job + " --quiet", &out), 0) << out;
  const double local_s = Now() - t0;
  std::filesystem::rename(d / "ws", d / "ws_local");
  std::filesystem::remove_all(d / "blocked");
  testing::WriteText(d / "blocked", "a file where s2's source folder should be rendered\n");

  t0 = Now();
  ASSERT_EQ(testing::RunRecon("run " + job + " --executor slurm", &out), 0) << out;
  const double submit_s = Now() - t0;
  EXPECT_EQ(CountOf(out, "submitted "), kRgbdStages) << out;
  EXPECT_NE(out.find("slurm job ids: "), std::string::npos) << out;
  WaitUntilIdle();
  const double done_s = Now() - t0;

  std::string status;
  ASSERT_EQ(testing::RunRecon("status " + job, &status), 0) << status;
  for (const StageIdentity& s : StageTable()) {
    EXPECT_NE(StatusLine(status, "s1", s.name).find("up to date"), std::string::npos) << status;
    if (s.id == StageId::kCalibrateExtrinsics) continue;  // not run, so not submitted, for an RGB-D session
    EXPECT_NE(StatusLine(status, "s1", s.name).find("COMPLETED"), std::string::npos) << status;
  }
  EXPECT_TRUE(FileExists(d / "ws/s1/60_map/map.ply"));
  const std::string failed = StatusLine(status, "s2", "extract_frames");
  EXPECT_NE(failed.find("FAILED exit 1:0"), std::string::npos) << status;
  const size_t log_at = failed.find(" log ");
  ASSERT_NE(log_at, std::string::npos) << status;
  const std::string log = failed.substr(log_at + 5, failed.rfind(']') - log_at - 5);
  EXPECT_NE(testing::ReadText(log).find(d / "blocked"), std::string::npos) << log << " names the blocking file";
  EXPECT_NE(testing::ReadText(log).find(", 1 CPUs"), std::string::npos) << "-c from job.threads: 1";
  EXPECT_NE(StatusLine(status, "s2", "fuse_map").find("CANCELLED"), std::string::npos) << status;
  EXPECT_FALSE(FileExists(d / "ws/s2/10_frames/manifest.yaml"));

  const std::string s1_manifests = Manifests(d / "ws/s1");
  std::filesystem::remove(d / "blocked");
  ASSERT_EQ(testing::RunRecon("run " + job + " --executor slurm --wait", &out), 0) << out;
  EXPECT_EQ(CountOf(out, "submitted "), kRgbdStages) << out;
  EXPECT_EQ(CountOf(out, "(s2)"), kRgbdStages) << out;
  EXPECT_EQ(out.find("(s1"), std::string::npos) << "s1 is up to date and not submitted again:\n" << out;
  EXPECT_EQ(Manifests(d / "ws/s1"), s1_manifests);
  for (const char* s : {"s1", "s2"}) {
    const std::string cmp = std::string(RECON_SOURCE_DIR) + "/benchmarks/refactor/compare_workspaces.sh " +
                            (d / "ws_local/") + s + " " + (d / "ws/") + s;
    EXPECT_EQ(testing::RunCommand(cmp, &out), 0) << out;
  }
  ASSERT_EQ(testing::RunRecon("run " + job + " --executor slurm", &out), 0) << out;
  EXPECT_NE(out.find("nothing submitted"), std::string::npos) << out;
  std::printf("two sessions x %zu stages: local run %.2f s; slurm submit returned in %.2f s, done after %.2f s\n",
              StageTable().size(), local_s, submit_s, done_s);
}

TEST_F(SlurmExecutor, ASecondSubmitWhileQueuedIsRefusedAndCancelStopsWhatWasSubmitted) {
  testing::TempDir d;
  const std::string job = WriteTwoSessionJob(d);
  std::string out;
  ASSERT_EQ(testing::RunRecon("run " + job + " --executor slurm", &out), 0) << out;
  // Held at once, so the small job cannot finish before the cancel (it did, on a fast run): whatever
  // already runs is not held (scontrol's complaint about it is ignored); the last stages are pending.
  const size_t ids_at = out.find("slurm job ids: ");
  ASSERT_NE(ids_at, std::string::npos) << out;
  const size_t ids_from = ids_at + std::strlen("slurm job ids: ");
  const std::string ids = out.substr(ids_from, out.find(" (", ids_from) - ids_from);
  std::string held;
  testing::RunCommand("scontrol hold " + ids, &held);
  EXPECT_EQ(testing::RunRecon("run " + job + " --executor slurm", &out), 2) << out;
  EXPECT_NE(out.find("recon cancel"), std::string::npos) << out;
  ASSERT_EQ(testing::RunRecon("cancel " + job, &out), 0) << out;
  int cancelled = -1;
  EXPECT_EQ(std::sscanf(out.c_str(), "cancelled %d", &cancelled), 1) << out;
  EXPECT_GT(cancelled, 0) << out;
  WaitUntilIdle();
  ASSERT_EQ(testing::RunRecon("status " + job, &out), 0) << out;
  // CANCELLED while slurmctld still holds the record; seen as UNKNOWN on some runs of the suite
  // (no accounting here to ask instead; not understood yet, see the issue 21 notes). Either way
  // nothing of the cancelled tasks ran.
  const std::string line = StatusLine(out, "s1", "fuse_map");
  EXPECT_TRUE(line.find("CANCELLED") != std::string::npos || line.find("UNKNOWN") != std::string::npos) << out;
  EXPECT_NE(line.find("never started"), std::string::npos) << out;
  EXPECT_FALSE(FileExists(d / "ws/s1/60_map/manifest.yaml"));
}

// job.slurm.items_per_task: with the frames extracted (the chunk counts need them), the per-frame
// and per-pair stages run as chunk arrays plus a merge per session, byte-identical to a local run.
TEST_F(SlurmExecutor, AChunkedSessionIsByteIdenticalToLocal) {
  testing::TempDir d;
  const std::string job = d / "job.yaml";
  testing::WriteText(
      job,
      "schema_version: 1\njob: {workspace: ws, threads: 1, slurm: {items_per_task: 2}}\nsessions:\n"
      "  - {name: s1, source: synthetic, synthetic: {preset: middle, trajectory: trail, num_frames: 5}}\n"
      "stages:\n  fuse_map: {preview: false}\n");
  std::string out;
  ASSERT_EQ(testing::RunRecon("run " + job + " --quiet", &out), 0) << out;
  std::filesystem::rename(d / "ws", d / "ws_local");
  ASSERT_EQ(testing::RunRecon("run " + job + " --quiet --until extract_frames", &out), 0) << out;
  const double t0 = Now();
  ASSERT_EQ(testing::RunRecon("run " + job + " --executor slurm --wait", &out), 0) << out;
  const double slurm_s = Now() - t0;
  // 5 frames: 3 feature chunks; 4 pairs: 2 pair chunks; each with a merge.
  EXPECT_NE(out.find("cache_features.chunks"), std::string::npos) << out;
  EXPECT_NE(out.find("array 0-2 (s1)"), std::string::npos) << out;
  EXPECT_NE(out.find("filter_correspondences.merge"), std::string::npos) << out;
  EXPECT_EQ(CountOf(out, "submitted "), kRgbdStages - 1 + 2) << out;
  EXPECT_FALSE(std::filesystem::exists(d / "ws/s1/20_features/parts"));
  const std::string cmp = std::string(RECON_SOURCE_DIR) + "/benchmarks/refactor/compare_workspaces.sh " +
                          (d / "ws_local/s1") + " " + (d / "ws/s1");
  EXPECT_EQ(testing::RunCommand(cmp, &out), 0) << out;
  std::printf("one session, 3 + 2 chunks: slurm submit to done %.2f s (7 arrays)\n", slurm_s);
}

// Detectable without a cluster: with sinfo naming other nodes, a workspace on node-local storage
// is refused before anything is written.
TEST(SlurmWorkspaceCheck, ANodeLocalWorkspaceWithOtherNodesIsRefusedNamingIt) {
  testing::TempDir d;
  testing::WriteText(d / "bin/sinfo", "#!/bin/sh\nprintf 'node01\\nnode02\\n'\n");
  testing::WriteText(d / "bin/sbatch", "#!/bin/sh\necho sbatch must not be called >&2; exit 1\n");
  const std::string ws = "/dev/shm/recon-slurm-check-" + std::to_string(getpid());
  testing::WriteText(d / "job.yaml",
                     "schema_version: 1\njob: {workspace: " + ws + "}\nsessions:\n  - {name: a, source: synthetic}\n");
  std::string out;
  const int rc =
      testing::RunCommand("chmod +x " + (d / "bin/sinfo") + " " + (d / "bin/sbatch") + " && PATH=" + (d / "bin") +
                              ":$PATH " + testing::BinPath("recon") + " run " + (d / "job.yaml") + " --executor slurm",
                          &out);
  EXPECT_EQ(rc, 2) << out;
  EXPECT_NE(out.find(ws), std::string::npos) << out;
  EXPECT_NE(out.find("node01, node02"), std::string::npos) << out;
  EXPECT_NE(out.find("every node mounts"), std::string::npos) << out;
  EXPECT_FALSE(DirExists(ws));
}

}  // namespace
}  // namespace recon
