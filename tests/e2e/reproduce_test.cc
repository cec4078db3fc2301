// `make reproduce` (benchmarks/accuracy/reproduce.sh) on a cheap subset: one paper experiment and
// one slam6d scenario, 4 frames per session. The README it writes must hold the paper's published
// row and, for every session that ran, a row with our counts: the medians of its stats.csv, and the
// frames and final ATE of its refine_bundle folder. Nothing else is run.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <sstream>

#include "pipeline/io/file_util.h"
#include "pipeline/io/manifest.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

namespace fs = std::filesystem;

// The cells of each markdown table row of text ("| a | b |" -> {"a", "b"}), trimmed.
std::vector<std::vector<std::string>> TableRows(const std::string& text) {
  std::vector<std::vector<std::string>> rows;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    if (line.size() < 2 || line[0] != '|') continue;
    std::vector<std::string> cells;
    std::istringstream cols(line.substr(1));
    for (std::string c; std::getline(cols, c, '|');) {
      c.erase(0, c.find_first_not_of(' '));
      c.erase(c.find_last_not_of(' ') + 1);
      cells.push_back(c);
    }
    rows.push_back(cells);
  }
  return rows;
}

const std::vector<std::string>* FindRow(const std::vector<std::vector<std::string>>& rows, const std::string& a,
                                        const std::string& b) {
  for (const auto& r : rows)
    if (r.size() >= 2 && r[0] == a && r[1] == b) return &r;
  return nullptr;
}

// Median of one column of a CSV file with a header line.
double ColumnMedian(const std::string& csv, const std::string& column, int* rows_out) {
  std::istringstream in(ReadFileToString(csv));
  std::string line;
  std::getline(in, line);
  std::vector<std::string> header;
  std::istringstream h(line);
  for (std::string c; std::getline(h, c, ',');) header.push_back(c);
  const auto col = std::find(header.begin(), header.end(), column) - header.begin();
  EXPECT_LT(static_cast<size_t>(col), header.size()) << column << " in " << csv;
  std::vector<double> v;
  while (std::getline(in, line)) {
    std::istringstream f(line);
    std::string c;
    for (long k = 0; k <= col && std::getline(f, c, ','); ++k) {
    }
    v.push_back(std::stod(c));
  }
  *rows_out = static_cast<int>(v.size());
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : (v[v.size() / 2 - 1] + v[v.size() / 2]) / 2;
}

TEST(Reproduce, TheReadmeHasARowPerExperimentWithOurCounts) {
  testing::TempDir d;
  const std::string build = fs::path(testing::BinPath("recon")).parent_path().parent_path().string();
  std::string out;
  const int rc =
      testing::RunCommand("REPRODUCE_EXPERIMENTS='paper_far slam6d_stationary' REPRODUCE_OUT=" + (d / "r") +
                              " RECON_SET='stages.extract_frames.max_frames=4' bash " + std::string(RECON_SOURCE_DIR) +
                              "/benchmarks/accuracy/reproduce.sh " + build + " 2 2>&1",
                          &out);
  ASSERT_EQ(rc, 0) << out;
  const std::string readme = ReadFileToString(d / "r/README.md");
  const auto rows = TableRows(readme);
  EXPECT_EQ(readme.find("middle"), std::string::npos) << "an experiment not asked for:\n" << readme;
  EXPECT_FALSE(DirExists(d / "r/paper_middle"));

  // The published row, then ours per session: the medians over its consecutive pairs.
  const auto* paper = FindRow(rows, "far", "paper (one pair)");
  ASSERT_NE(paper, nullptr) << readme;
  EXPECT_EQ(std::vector<std::string>(paper->begin() + 2, paper->end()),
            (std::vector<std::string>{"1", "324", "317", "278", "108"}));
  int sessions = 0;
  for (const auto& e : fs::directory_iterator(d / "r/paper_far")) {
    const std::string stats = e.path().string() + "/30_correspondences/stats.csv";
    if (!FileExists(stats)) continue;
    ++sessions;
    const std::string session = e.path().filename().string();
    const auto* ours = FindRow(rows, "far", "ours: " + session);
    ASSERT_NE(ours, nullptr) << session << "\n" << readme;
    ASSERT_EQ(ours->size(), 7u);
    int pairs = 0;
    const char* columns[] = {"matches", "after_angle", "after_lift", "after_curvature"};
    for (int k = 0; k < 4; ++k) {
      const double median = ColumnMedian(stats, columns[k], &pairs);
      EXPECT_NEAR(std::stod((*ours)[3 + k]), median, 1e-6 * std::max(1.0, median)) << session << " " << columns[k];
    }
    EXPECT_EQ(std::stoi((*ours)[2]), pairs) << session;
    EXPECT_EQ(pairs, 3) << "4 frames, consecutive pairs";
  }
  EXPECT_GE(sessions, 1);

  // slam6d: a row per session with the frames and the final ATE of its 50_refined folder.
  sessions = 0;
  for (const auto& e : fs::directory_iterator(d / "r/slam6d_stationary")) {
    const std::string refined = e.path().string() + "/50_refined";
    if (!FileExists(refined + "/manifest.yaml")) continue;
    ++sessions;
    const std::string session = e.path().filename().string();
    const auto* ours = FindRow(rows, "stationary", session);
    ASSERT_NE(ours, nullptr) << session << "\n" << readme;
    ASSERT_EQ(ours->size(), 8u);
    EXPECT_EQ(std::stoll((*ours)[2]), ReadManifest(refined).counts.at("frames"));
    EXPECT_EQ((*ours)[2], "4");
    const double ate_cm = 100 * testing::AteRmseFromJson(ReadFileToString(refined + "/metrics.json"), "final");
    EXPECT_NEAR(std::stod((*ours)[6]), ate_cm, 0.0051) << session;
  }
  EXPECT_EQ(sessions, 1);
}

}  // namespace
}  // namespace recon
