// g2o text export / import of pose graphs.
#include <gtest/gtest.h>

#include <dirent.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <random>
#include <sstream>

#include "pipeline/core/error.h"
#include "pipeline/io/file_util.h"
#include "pipeline/optim/g2o.h"

namespace recon {
namespace {

using Matrix6d = Eigen::Matrix<double, 6, 6>;

std::string TempDir() {
  char tmpl[] = "/tmp/optim_g2o_test_XXXXXX";
  const char* d = mkdtemp(tmpl);
  EXPECT_NE(d, nullptr);
  return d ? d : "/tmp";
}

Rigid3d RandomPose(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Quaterniond q(n(rng), n(rng), n(rng), n(rng));
  return Rigid3d(q.normalized(), Eigen::Vector3d(n(rng), n(rng), n(rng)));
}

Matrix6d RandomInformation(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Matrix6d a;
  for (int r = 0; r < 6; ++r)
    for (int c = 0; c < 6; ++c) a(r, c) = n(rng);
  return a * a.transpose() + Matrix6d::Identity();
}

TEST(OptimG2o, ExportThenImportReproducesPosesAndEdges) {
  std::mt19937_64 rng(42);
  std::vector<Rigid3d> poses;
  for (int k = 0; k < 12; ++k) poses.push_back(RandomPose(rng));
  std::vector<PoseGraphEdge> edges;
  for (int k = 0; k + 1 < 12; ++k) {
    PoseGraphEdge e;
    e.i = k;
    e.j = k + 1;
    e.j_from_i = RandomPose(rng);
    e.information = RandomInformation(rng);
    edges.push_back(e);
  }
  PoseGraphEdge loop;
  loop.i = 11;
  loop.j = 2;  // loop edges may point backwards
  loop.j_from_i = RandomPose(rng);
  loop.information = RandomInformation(rng);
  loop.kind = PoseGraphEdge::kLoop;
  edges.push_back(loop);

  const std::string path = JoinPath(TempDir(), "graph.g2o");
  WriteG2o(path, poses, edges, 0);
  const G2oGraph g = ReadG2o(path);
  ASSERT_EQ(g.world_from_cam.size(), poses.size());
  ASSERT_EQ(g.edges.size(), edges.size());
  ASSERT_EQ(g.fixed_frames, std::vector<frame_id_t>{0});
  for (size_t k = 0; k < poses.size(); ++k) {
    EXPECT_EQ(g.vertex_ids[k], int64_t(k));
    EXPECT_LT((g.world_from_cam[k].translation - poses[k].translation).norm(), 1e-14);
    EXPECT_LT(g.world_from_cam[k].rotation.angularDistance(poses[k].rotation), 1e-14);
  }
  for (size_t k = 0; k < edges.size(); ++k) {
    EXPECT_EQ(g.edges[k].i, edges[k].i);
    EXPECT_EQ(g.edges[k].j, edges[k].j);
    EXPECT_EQ(g.edges[k].kind, edges[k].kind) << k;
    EXPECT_LT((g.edges[k].j_from_i.translation - edges[k].j_from_i.translation).norm(), 1e-13);
    EXPECT_LT(g.edges[k].j_from_i.rotation.angularDistance(edges[k].j_from_i.rotation), 1e-14);
    EXPECT_LT((g.edges[k].information - edges[k].information).cwiseAbs().maxCoeff(),
              1e-14 * edges[k].information.cwiseAbs().maxCoeff());
  }
  // The write was atomic: no temporary file is left next to the graph.
  std::vector<std::string> names;
  if (DIR* d = opendir(ParentDir(path).c_str())) {
    while (dirent* ent = readdir(d))
      if (ent->d_name[0] != '.') names.push_back(ent->d_name);
    closedir(d);
  }
  EXPECT_EQ(names, std::vector<std::string>{"graph.g2o"});
  std::remove(path.c_str());
  rmdir(ParentDir(path).c_str());
}

TEST(OptimG2o, WritesG2oConventions) {
  // Our j_from_i is written as g2o's i_from_j; information rows/cols 3-5 are scaled by 2 (g2o's
  // rotation error is the quaternion vector part, half our small-angle vector):
  // diag(1..6) with a (0,3) cross term 0.5 becomes diag(1, 2, 3, 16, 20, 24), (0,3) = 1.
  PoseGraphEdge e;
  e.i = 0;
  e.j = 1;
  e.j_from_i = Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(-1, 0, 0));
  e.information = Matrix6d::Zero();
  e.information.diagonal() << 1, 2, 3, 4, 5, 6;
  e.information(0, 3) = e.information(3, 0) = 0.5;
  const std::vector<Rigid3d> poses = {Rigid3d(), Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(1, 0, 0))};
  const std::string text = FormatG2o(poses, {e}, 0);
  EXPECT_NE(text.find("VERTEX_SE3:QUAT 1 1 0 0 0 0 0 1\n"), std::string::npos) << text;
  EXPECT_NE(text.find("FIX 0\n"), std::string::npos);
  EXPECT_NE(text.find("EDGE_SE3:QUAT 0 1 1 0 0 0 0 0 1 1 0 0 1 0 0 2 0 0 0 0 3 0 0 0 16 0 0 20 0 24\n"),
            std::string::npos)
      << text;
}

TEST(OptimG2o, ForeignFilesUseIdOrderAndNeighbourRuleForEdgeKinds) {
  // No rgbd-recon header: vertex ids 10, 20, 30 map to frames 0, 1, 2; |j - i| != 1 by file id -> loop.
  const std::string text =
      "VERTEX_SE3:QUAT 30 0 0 3 0 0 0 1\n"
      "VERTEX_SE3:QUAT 10 0 0 1 0 0 0 1\n"
      "VERTEX_SE3:QUAT 11 0 0 2 0 0 0 1\n"
      "EDGE_SE3:QUAT 10 11 0 0 1 0 0 0 1 1 0 0 0 0 0 1 0 0 0 0 1 0 0 0 1 0 0 1 0 1\n"
      "EDGE_SE3:QUAT 11 30 0 0 1 0 0 0 1 1 0 0 0 0 0 1 0 0 0 0 1 0 0 0 1 0 0 1 0 1\n";
  const G2oGraph g = ParseG2o(text, "mem.g2o");
  ASSERT_EQ(g.vertex_ids, (std::vector<int64_t>{10, 11, 30}));
  EXPECT_DOUBLE_EQ(g.world_from_cam[2].translation.z(), 3.0);
  ASSERT_EQ(g.edges.size(), 2u);
  EXPECT_EQ(g.edges[0].i, 0u);
  EXPECT_EQ(g.edges[0].j, 1u);
  EXPECT_EQ(g.edges[0].kind, PoseGraphEdge::kOdometry);
  EXPECT_EQ(g.edges[1].kind, PoseGraphEdge::kLoop);
  // i_from_j translation (0, 0, 1) -> j_from_i (0, 0, -1); rotation information scaled by 1/4.
  EXPECT_DOUBLE_EQ(g.edges[0].j_from_i.translation.z(), -1.0);
  EXPECT_DOUBLE_EQ(g.edges[0].information(3, 3), 0.25);
  EXPECT_DOUBLE_EQ(g.edges[0].information(0, 0), 1.0);
}

void ExpectParseError(const std::string& text, const std::string& needle) {
  try {
    ParseG2o(text, "bad.g2o");
    ADD_FAILURE() << "no throw for: " << text;
  } catch (const InputError& e) {
    EXPECT_EQ(e.path(), "bad.g2o");
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(OptimG2o, MalformedInputThrowsWithLineNumber) {
  const std::string v0 = "VERTEX_SE3:QUAT 0 0 0 0 0 0 0 1\n";
  const std::string v1 = "VERTEX_SE3:QUAT 1 1 0 0 0 0 0 1\n";
  const std::string info = " 1 0 0 0 0 0 1 0 0 0 0 1 0 0 0 1 0 0 1 0 1";
  ExpectParseError("# c\n" + v0 + "VERTEX_SE3:QUAT 1 1 0 0 0 0 1\n", "line 3: VERTEX_SE3:QUAT needs 8 fields");
  ExpectParseError(v0 + "VERTEX_SE3:QUAT 1 1 0 zero 0 0 0 1\n", "line 2: 'zero' is not a number");
  ExpectParseError(v0 + "VERTEX_SE3:QUAT 1 1 0 0 0 0 0 0\n", "line 2: quaternion has zero norm");
  ExpectParseError(v0 + "VERTEX_SE3:QUAT 0 1 0 0 0 0 0 1\n", "line 2: duplicate vertex id 0");
  ExpectParseError(v0 + "VERTEX_SE3:QUAT -4 1 0 0 0 0 0 1\n", "line 2: '-4' is not a non-negative integer id");
  ExpectParseError(v0 + v1 + "EDGE_SE3:QUAT 0 1 0 0 0 0 0 0 1 1 0\n", "line 3: EDGE_SE3:QUAT needs 30 fields");
  ExpectParseError(v0 + v1 + "EDGE_SE3:QUAT 0 7 0 0 0 0 0 0 1" + info + "\n", "line 3: edge names unknown vertex 7");
  ExpectParseError(v0 + v1 + "EDGE_SE3:QUAT 0 1 0 0 nan 0 0 0 1" + info + "\n", "line 3: 'nan' is not finite");
  ExpectParseError(v0 + "VERTEX_SE2 1 0 0 0\n", "line 2: unsupported element 'VERTEX_SE2'");
  ExpectParseError(v0 + "FIX 9\n", "line 2: FIX names unknown vertex 9");
  EXPECT_THROW(ReadG2o("/nonexistent/graph.g2o"), InputError);
  // Comments, blank lines and CRLF line ends are fine.
  EXPECT_EQ(ParseG2o("\n# x\r\n" + v0 + "  \r\n", "ok.g2o").world_from_cam.size(), 1u);
}

// The reading loop of Ceres' pose_graph_3d example (examples/slam/common/read_g2o.h): only
// VERTEX_SE3:QUAT and EDGE_SE3:QUAT, anything else ends the read with failure.
struct CeresStyleGraph {
  std::map<int, Rigid3d> poses;
  struct Constraint {
    int a, b;
    Rigid3d t_be;
    Matrix6d information;
  };
  std::vector<Constraint> constraints;
};
bool ReadLikeCeresExample(const std::string& text, CeresStyleGraph* g) {
  std::istringstream in(text);
  std::string type;
  while (in.good()) {
    in >> type;
    if (type == "VERTEX_SE3:QUAT") {
      int id;
      double v[7];
      in >> id >> v[0] >> v[1] >> v[2] >> v[3] >> v[4] >> v[5] >> v[6];
      if (g->poses.count(id)) return false;
      g->poses[id] =
          Rigid3d(Eigen::Quaterniond(v[6], v[3], v[4], v[5]).normalized(), Eigen::Vector3d(v[0], v[1], v[2]));
    } else if (type == "EDGE_SE3:QUAT") {
      CeresStyleGraph::Constraint c;
      double v[7];
      in >> c.a >> c.b >> v[0] >> v[1] >> v[2] >> v[3] >> v[4] >> v[5] >> v[6];
      c.t_be = Rigid3d(Eigen::Quaterniond(v[6], v[3], v[4], v[5]).normalized(), Eigen::Vector3d(v[0], v[1], v[2]));
      for (int r = 0; r < 6 && in.good(); ++r)
        for (int k = r; k < 6 && in.good(); ++k) {
          in >> c.information(r, k);
          c.information(k, r) = c.information(r, k);
        }
      g->constraints.push_back(c);
    } else {
      return false;  // "Unknown data type"
    }
    in >> std::ws;
  }
  return !in.fail() || in.eof();
}

TEST(OptimG2o, PlainFileLoadsInTheCeresExampleReaderAndMarksOnlyLoops) {
  std::mt19937_64 rng(7);
  std::vector<Rigid3d> poses;
  for (int k = 0; k < 6; ++k) poses.push_back(RandomPose(rng));
  std::vector<PoseGraphEdge> edges;
  for (int k = 0; k < 6; ++k) {
    PoseGraphEdge e;
    e.i = k, e.j = (k + 1) % 6;  // 5 -> 0 closes the loop
    e.kind = k == 5 ? PoseGraphEdge::kLoop : PoseGraphEdge::kOdometry;
    e.j_from_i = RandomPose(rng);
    e.information = RandomInformation(rng);
    edges.push_back(e);
  }
  CeresStyleGraph g;
  EXPECT_FALSE(ReadLikeCeresExample(FormatG2o(poses, edges), &g)) << "header, loop marks and FIX stop that reader";
  g = {};
  const std::string plain = FormatG2o(poses, edges, 0, {.header_and_loop_marks = false, .fix = false});
  ASSERT_TRUE(ReadLikeCeresExample(plain, &g));
  ASSERT_EQ(g.poses.size(), poses.size());
  ASSERT_EQ(g.constraints.size(), edges.size());
  for (size_t k = 0; k < poses.size(); ++k) EXPECT_TRUE(g.poses[k].ToMatrix().isApprox(poses[k].ToMatrix(), 1e-12));
  for (size_t k = 0; k < edges.size(); ++k) {
    EXPECT_EQ(g.constraints[k].a, int(edges[k].i));
    EXPECT_EQ(g.constraints[k].b, int(edges[k].j));
    // Ceres' t_be is the pose of b in a's frame: (our j_from_i)^-1.
    EXPECT_TRUE(g.constraints[k].t_be.ToMatrix().isApprox(edges[k].j_from_i.Inverse().ToMatrix(), 1e-12));
  }
  // The g2o file: one "# recon:loop" line, right before the one loop edge.
  const std::string full = FormatG2o(poses, edges);
  std::istringstream in(full);
  int marks = 0;
  std::string line, prev;
  while (std::getline(in, line)) {
    if (line == "# recon:loop") ++marks;
    if (line.rfind("EDGE_SE3:QUAT 5 0 ", 0) == 0) EXPECT_EQ(prev, "# recon:loop");
    if (line.rfind("EDGE_SE3:QUAT 0 1 ", 0) == 0) EXPECT_NE(prev, "# recon:loop");
    prev = line;
  }
  EXPECT_EQ(marks, 1);
}

TEST(OptimG2o, EdgesAsSolvedDropSwitchedOffLoopsAndWeighSwitchableOnes) {
  std::vector<PoseGraphEdge> edges(4);
  std::vector<PoseGraphEdgeResult> results(4);
  for (int k = 0; k < 4; ++k) edges[k].i = k, edges[k].j = k + 1, edges[k].information = 4 * Matrix6d::Identity();
  edges[1].kind = edges[2].kind = PoseGraphEdge::kLoop;
  results[1].switch_value = 0.5;  // active, half weight
  results[2].switch_value = 0.01, results[2].active = false;
  results[3].active = false;  // an odometry edge outside the component stays
  const std::vector<PoseGraphEdge> solved = EdgesAsSolved(edges, results);
  ASSERT_EQ(solved.size(), 3u);
  EXPECT_EQ(solved[1].i, 1u);
  EXPECT_DOUBLE_EQ(solved[1].information(0, 0), 4 * 0.25);
  EXPECT_EQ(solved[2].i, 3u);
  EXPECT_DOUBLE_EQ(solved[2].information(0, 0), 4.0);
  EXPECT_DOUBLE_EQ(solved[0].information(0, 0), 4.0);
}

}  // namespace
}  // namespace recon
