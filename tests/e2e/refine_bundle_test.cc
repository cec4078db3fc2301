// refine_bundle end to end on synthetic sessions with exact ground truth: loop closures found by
// place recognition on a loop and none accepted on a trail that never revisits, the refined
// trajectory better than the odometry, the artifacts (g2o reads back, Ceres report, loops table),
// determinism across thread counts, and bad input.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>

#include "pipeline/io/file_util.h"
#include "pipeline/io/manifest.h"
#include "pipeline/io/tum_trajectory.h"
#include "pipeline/optim/g2o.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

int Recon(const std::string& args, std::string* out) { return testing::RunRecon(args, out); }
std::string WriteJob(const testing::TempDir& d, const std::string& synthetic, const std::string& stages = "") {
  return testing::WriteSyntheticJob(d, synthetic, stages);
}

struct LoopRow {
  int query = 0, candidate = 0, rank = 0;
  std::string decision, reason;
  double score = 0, ref_error_m = -1, ref_error_deg = -1;
  bool active = false;
};

std::vector<LoopRow> ReadLoops(const std::string& path) {
  std::vector<LoopRow> rows;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::vector<std::string> f;
    std::stringstream ss(line);
    std::string x;
    while (std::getline(ss, x, '\t')) f.push_back(x);
    if (f.size() != 19) ADD_FAILURE() << "loops.tsv row with " << f.size() << " fields: " << line;
    if (f.size() != 19) continue;
    LoopRow r;
    r.query = std::stoi(f[0]);
    r.candidate = std::stoi(f[1]);
    r.rank = std::stoi(f[2]);
    r.score = std::stod(f[7]);
    r.decision = f[10];
    r.reason = f[11];
    r.active = f[16] == "1";
    if (f[17] != "-") r.ref_error_m = std::stod(f[17]), r.ref_error_deg = std::stod(f[18]);
    rows.push_back(r);
  }
  return rows;
}

double AteRmse(const std::string& metrics_json, const std::string& which) {
  return testing::AteRmseFromJson(metrics_json, which);
}

constexpr const char* kLoop =
    "{preset: far, trajectory: loop, num_frames: 40, step_m: 0.03, step_deg: 2.0, noise: {enabled: true}}";

TEST(RefineBundle, SyntheticLoopIsClosedAndBeatsOdometry) {
  testing::TempDir d;
  const std::string job = WriteJob(d, kLoop, "  refine_bundle: {loops: {min_separation_frames: 12}}\n");
  std::string out;
  ASSERT_EQ(Recon("run " + job + " --until refine_bundle --quiet", &out), 0) << out;
  const std::string dir = d / "ws/s/50_refined";
  const std::vector<LoopRow> loops = ReadLoops(dir + "/loops.tsv");
  ASSERT_FALSE(loops.empty());
  // No false loop: every accepted candidate joins views of the same place (its transform is right
  // to a few cm at 2.5 m; wide-baseline loops are less precise than consecutive pairs). The
  // closing revisit: a query among the last frames whose candidate is among the first ones,
  // ranked within top_k, accepted and active in the graph.
  bool closing = false;
  for (const LoopRow& r : loops) {
    if (r.decision == "accept") {
      EXPECT_GE(r.score, 0.5);
      EXPECT_GE(r.ref_error_m, 0.0);
      EXPECT_LT(r.ref_error_m, 0.10) << r.query << "-" << r.candidate;
      EXPECT_LT(r.ref_error_deg, 2.0) << r.query << "-" << r.candidate;
    }
    if (r.query >= 36 && r.candidate <= 3 && r.decision == "accept" && r.active) closing = true;
    EXPECT_LE(r.rank, 3);
  }
  EXPECT_TRUE(closing) << testing::ReadText(dir + "/loops.tsv");
  const std::string metrics = testing::ReadText(dir + "/metrics.json");
  const double odo = AteRmse(metrics, "odometry"), pg = AteRmse(metrics, "pose_graph"), fin = AteRmse(metrics, "final");
  EXPECT_LT(pg, odo);
  EXPECT_LT(fin, 0.6 * odo) << "odometry " << odo << " pose graph " << pg << " final " << fin;
  // Artifacts: trajectory of every frame, the graph reads back with its loop edges, Ceres report.
  EXPECT_EQ(ReadTumTrajectory(dir + "/trajectory.tum").size(), 40u);
  EXPECT_EQ(ReadTumTrajectory(dir + "/trajectory_pose_graph.tum").size(), 40u);
  const G2oGraph g = ReadG2o(dir + "/graph.g2o");
  EXPECT_EQ(g.world_from_cam.size(), 40u);
  int loop_edges = 0;
  for (const auto& e : g.edges) loop_edges += e.kind == PoseGraphEdge::kLoop;
  const Manifest m = ReadManifest(dir);
  // graph.g2o holds the loop-kind edges the solve kept active (loops and robust window edges).
  EXPECT_EQ(loop_edges,
            m.counts.at("loops_active") + m.counts.at("window_edges") - m.counts.at("window_edges_inactive"));
  EXPECT_LE(m.counts.at("loops_active"), m.counts.at("loops_accepted"));
  EXPECT_GT(m.counts.at("loops_active"), 0);
  EXPECT_NE(testing::ReadText(dir + "/ceres_report.txt").find("# bundle adjustment"), std::string::npos);
  EXPECT_EQ(m.counts.at("frames_disconnected"), 0);
  // Rerun: up to date, nothing recomputed.
  ASSERT_EQ(Recon("run " + job + " --until refine_bundle", &out), 0) << out;
  EXPECT_NE(out.find("up to date"), std::string::npos) << out;
}

TEST(RefineBundle, NoFalseLoopOnATrailThatNeverRevisits) {
  testing::TempDir d;
  // A straight trail 0.8 m from the wall (the view is ~1 m wide there), 50 frames 3 cm apart:
  // frames 40 or more apart (1.2 m) never see the same wall patch; every candidate is a
  // different place, whatever its texture looks like.
  const std::string job =
      WriteJob(d, "{preset: near, trajectory: trail, num_frames: 50, step_m: 0.03, noise: {enabled: true}}",
               "  refine_bundle: {loops: {min_separation_frames: 40}, bundle_adjustment: {enabled: false}}\n");
  std::string out;
  ASSERT_EQ(Recon("run " + job + " --until refine_bundle --quiet", &out), 0) << out;
  const std::vector<LoopRow> loops = ReadLoops(d / "ws/s/50_refined/loops.tsv");
  EXPECT_FALSE(loops.empty());  // candidates were ranked and verified ...
  for (const LoopRow& r : loops) EXPECT_NE(r.decision, "accept") << r.query << "-" << r.candidate << " " << r.score;
  const std::string metrics = testing::ReadText(d / "ws/s/50_refined/metrics.json");
  // ... and without loops the pose graph keeps the odometry (a chain has no redundancy).
  EXPECT_NEAR(AteRmse(metrics, "final"), AteRmse(metrics, "odometry"), 1e-5);
}

TEST(RefineBundle, ByteIdenticalWithOneAndTwoThreads) {
  testing::TempDir a, b;
  const std::string syn =
      "{preset: far, trajectory: loop, num_frames: 16, step_m: 0.06, step_deg: 2.0, noise: {enabled: true}}";
  const std::string stages = "  refine_bundle: {loops: {min_separation_frames: 6}}\n";
  const std::string ja = WriteJob(a, syn, stages), jb = WriteJob(b, syn, stages);
  std::string out;
  ASSERT_EQ(Recon("run " + ja + " --until refine_bundle --threads 1 --quiet", &out), 0) << out;
  ASSERT_EQ(Recon("run " + jb + " --until refine_bundle --threads 2 --quiet", &out), 0) << out;
  for (const std::string f : {"trajectory.tum", "trajectory_pose_graph.tum", "graph.g2o", "loops.tsv", "frames.tsv"})
    EXPECT_EQ(Sha256File(a / ("ws/s/50_refined/" + f)), Sha256File(b / ("ws/s/50_refined/" + f))) << f;
  EXPECT_NE(testing::ReadText(a / "ws/s/50_refined/loops.tsv").find("accept"), std::string::npos);
}

TEST(RefineBundle, MissingOrCorruptUpstreamIsAClearError) {
  testing::TempDir d;
  const std::string job = WriteJob(d, "{preset: far, trajectory: trail, num_frames: 3}");
  std::string out;
  ASSERT_EQ(Recon("run " + job + " --until align_pairs --quiet", &out), 0) << out;
  // Odometry trajectory corrupted after align_pairs: its manifest digest no longer matches, the
  // stage names the file, exits non-zero and writes no refined trajectory.
  testing::WriteText(d / "ws/s/40_pairwise/trajectory.tum", "1000.0 0 0 nan 0 0 0 1\n");
  const int rc = Recon("run " + job + " --until refine_bundle --quiet", &out);
  EXPECT_NE(rc, 0) << out;
  EXPECT_NE(out.find("trajectory.tum"), std::string::npos) << out;
  EXPECT_FALSE(FileExists(d / "ws/s/50_refined/trajectory.tum"));
  EXPECT_FALSE(FileExists(d / "ws/s/50_refined/manifest.yaml"));
  // A bad option is a job error naming the key.
  const std::string bad = WriteJob(d, "{num_frames: 2}", "  refine_bundle: {loops: {top_k: 0}}\n");
  EXPECT_EQ(Recon("run " + bad + " --quiet", &out), 2) << out;
  EXPECT_NE(out.find("stages.refine_bundle.loops.top_k"), std::string::npos) << out;
}

}  // namespace
}  // namespace recon
