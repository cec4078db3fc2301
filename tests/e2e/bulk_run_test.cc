// Bulk runs (driver/job_runner.h): the sessions of a job run side by side within one thread
// budget; a failing session is reported and the others complete; --sessions selects by glob; and
// the artifacts are byte-identical whether the sessions run one after another or together, with
// one thread or two (benchmarks/refactor/compare_workspaces.sh masks the timing fields).
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <filesystem>

#include "pipeline/io/file_util.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

namespace fs = std::filesystem;

constexpr const char* kSynthetic = "{preset: middle, trajectory: trail, num_frames: 6}";

// Two synthetic sessions (syn_a, syn_b: other trajectories) and, with broken, a TUM session whose
// folder is empty (its first stage fails on bad input, exit 3).
std::string BulkJob(const testing::TempDir& d, bool broken, const std::string& job_keys) {
  fs::create_directories(d / "empty");
  const std::string job = d / "job.yaml";
  testing::WriteText(job, "schema_version: 1\njob: {workspace: ws, " + job_keys +
                              "}\nsessions:\n"
                              "  - {name: syn_a, source: synthetic, synthetic: " +
                              kSynthetic + "}\n" + (broken ? "  - {name: tum_empty, source: tum, path: empty}\n" : "") +
                              "  - {name: syn_b, source: synthetic, synthetic: {preset: middle, trajectory: loop, "
                              "num_frames: 6}}\n"
                              "stages:\n  fuse_map: {preview: false}\n");
  return job;
}

TEST(BulkRun, AFailingSessionIsReportedAndTheOthersComplete) {
  testing::TempDir d;
  const std::string job = BulkJob(d, true, "threads: 2");
  std::string out;
  EXPECT_EQ(testing::RunRecon("run " + job + " --quiet", &out), 3) << out;  // the failed session's exit code
  EXPECT_TRUE(FileExists(d / "ws/syn_a/60_map/manifest.yaml")) << out;
  EXPECT_TRUE(FileExists(d / "ws/syn_b/60_map/manifest.yaml")) << out;
  EXPECT_FALSE(FileExists(d / "ws/tum_empty/10_frames/manifest.yaml")) << out;
  EXPECT_NE(out.find("job: session syn_a                ok"), std::string::npos) << out;
  EXPECT_NE(out.find("job: session tum_empty            FAILED"), std::string::npos) << out;
  EXPECT_NE(out.find("job: 1 of 3 sessions failed"), std::string::npos) << out;
  EXPECT_NE(out.find("error: session tum_empty:"), std::string::npos) << out;
  // Each manifest says in clear which options and library versions made the folder.
  const std::string manifest = testing::ReadText(d / "ws/syn_a/30_correspondences/manifest.yaml");
  EXPECT_NE(manifest.find("\noptions:\n"), std::string::npos) << manifest;
  EXPECT_NE(manifest.find("  filters:\n"), std::string::npos) << manifest;
  EXPECT_NE(manifest.find("\ntools:\n"), std::string::npos) << manifest;
  EXPECT_NE(manifest.find("  opencv: 4."), std::string::npos) << manifest;
  // The job report lists every session, the failed one first, as failed (not "not run": it
  // stopped before any stage folder existed) with the runner's error, and says so above the table.
  const std::string report = testing::ReadText(d / "ws/report/index.html");
  for (const char* s : {"syn_a", "syn_b", "tum_empty"}) EXPECT_NE(report.find(s), std::string::npos) << s;
  EXPECT_TRUE(FileExists(d / "ws/tum_empty/run_error.txt")) << out;
  const nlohmann::json m = nlohmann::json::parse(testing::ReadText(d / "ws/report/metrics.json"));
  ASSERT_EQ(m["sessions"].size(), 3u);
  EXPECT_EQ(m["sessions"][0]["session"], "tum_empty");
  EXPECT_EQ(m["sessions"][0]["status"], "failed");
  EXPECT_EQ(m["sessions"][0]["error"]["exit_code"], 3);
  EXPECT_NE(m["sessions"][0]["error"]["message"].get<std::string>().find("rgb.txt"), std::string::npos)
      << m["sessions"][0]["error"];
  EXPECT_TRUE(m["sessions"][1]["error"].is_null());
  const size_t listed = report.find("Sessions whose last run failed");
  ASSERT_NE(listed, std::string::npos) << report;
  EXPECT_LT(listed, report.find("<table")) << "failures above the table";
  EXPECT_NE(report.find("tum_empty</a>: exit 3: ", listed), std::string::npos) << report;
  // A later run that succeeds clears the record (here: the ok session, once its record is faked).
  testing::WriteText(d / "ws/syn_a/run_error.txt", "exit_code: 1\nstage: fuse_map\nerror: \n");
  EXPECT_EQ(testing::RunRecon("run " + job + " --quiet --sessions syn_a", &out), 0) << out;
  EXPECT_FALSE(FileExists(d / "ws/syn_a/run_error.txt")) << out;
}

TEST(BulkRun, SessionsSelectedByGlob) {
  testing::TempDir d;
  const std::string job = BulkJob(d, true, "threads: 2");
  std::string out;
  EXPECT_EQ(testing::RunRecon("run " + job + " --quiet --until extract_frames --sessions 'syn_*'", &out), 0) << out;
  EXPECT_TRUE(FileExists(d / "ws/syn_a/10_frames/manifest.yaml")) << out;
  EXPECT_TRUE(FileExists(d / "ws/syn_b/10_frames/manifest.yaml")) << out;
  EXPECT_FALSE(fs::exists(d / "ws/tum_empty/10_frames")) << out;  // (the job report still has a page for it)
  // A glob that matches nothing is a usage error that lists the job's sessions.
  EXPECT_EQ(testing::RunRecon("run " + job + " --quiet --sessions 'lab_*'", &out), 2) << out;
  EXPECT_NE(out.find("sessions: syn_a, tum_empty, syn_b"), std::string::npos) << out;
}

TEST(BulkRun, ArtifactsIdenticalSerialOrSideBySideWithOneOrTwoThreads) {
  testing::TempDir d;
  const std::string job = BulkJob(d, false, "threads: 2");
  std::string out;
  // Serial with one thread, serial with two, side by side (one thread each).
  const std::vector<std::pair<std::string, std::string>> runs = {
      {"ws1", " --quiet --threads 1 --sessions-at-once 1"},
      {"ws2", " --quiet --threads 2 --sessions-at-once 1"},
      {"wsp", " --threads 2 --sessions-at-once 2"}};  // not quiet: the split is logged
  // Each run in the same folder (config hashes cover the session's absolute paths), then moved aside.
  for (const auto& [ws, flags] : runs) {
    EXPECT_EQ(testing::RunRecon("run " + job + flags, &out), 0) << out;
    if (ws == "wsp") {
      EXPECT_NE(out.find("2 sessions, 2 at once (threads 1+1)"), std::string::npos) << out;
    }
    fs::rename(d / "ws", d / ws);
  }
  for (const char* s : {"syn_a", "syn_b"})
    for (const char* ws : {"ws2", "wsp"}) {
      const std::string cmp = std::string(RECON_SOURCE_DIR) + "/benchmarks/refactor/compare_workspaces.sh " +
                              (d / "ws1/") + s + " " + (d / ws) + "/" + s;
      EXPECT_EQ(testing::RunCommand(cmp, &out), 0) << ws << " " << s << "\n" << out;
    }
}

}  // namespace
}  // namespace recon
