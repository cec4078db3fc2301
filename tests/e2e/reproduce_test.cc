// `make reproduce` (benchmarks/accuracy/reproduce.sh) on a cheap subset: one paper experiment and
// one slam6d scenario, 4 frames per session. The README it writes must hold the paper's published
// row and, for every session that ran, a row with our counts: the medians of its stats.csv, and the
// frames and final ATE of its refine_bundle folder. Nothing else is run.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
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

// The true-inlier precision of the matches left after angle, lift and the three filters, over all
// pairs of quality.csv (the matches with depth in both frames; a true one is within the reference motion).
double PrecisionAfterThreeFilters(const std::string& csv) {
  std::istringstream in(ReadFileToString(csv));
  std::string line;
  std::getline(in, line);
  std::map<std::string, size_t> col;
  std::istringstream h(line);
  size_t k = 0;
  for (std::string c; std::getline(h, c, ',');) col[c] = k++;
  double kept = 0, kept_true = 0;
  while (std::getline(in, line)) {
    std::vector<double> v;
    std::istringstream f(line);
    for (std::string c; std::getline(f, c, ',');) v.push_back(std::stod(c));
    kept += v.at(col.at("with_depth"));
    kept_true += v.at(col.at("true_inliers"));
    for (const char* step : {"angle", "lift", "distance", "area", "curvature"}) {
      const double t = v.at(col.at(std::string(step) + "_rejected_true"));
      kept -= t + v.at(col.at(std::string(step) + "_rejected_false"));
      kept_true -= t;
    }
  }
  return kept_true / kept;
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
            (std::vector<std::string>{"1", "324", "317", "278", "108", "\xe2\x80\x93"}));
  int sessions = 0;
  for (const auto& e : fs::directory_iterator(d / "r/paper_far")) {
    const std::string stats = e.path().string() + "/30_correspondences/stats.csv";
    if (!FileExists(stats)) continue;
    ++sessions;
    const std::string session = e.path().filename().string();
    const auto* ours = FindRow(rows, "far", "ours: " + session);
    ASSERT_NE(ours, nullptr) << session << "\n" << readme;
    ASSERT_EQ(ours->size(), 8u);
    int pairs = 0;
    const char* columns[] = {"matches", "after_angle", "after_lift", "after_curvature"};
    for (int k = 0; k < 4; ++k) {
      const double median = ColumnMedian(stats, columns[k], &pairs);
      EXPECT_NEAR(std::stod((*ours)[3 + k]), median, 1e-6 * std::max(1.0, median)) << session << " " << columns[k];
    }
    EXPECT_EQ(std::stoi((*ours)[2]), pairs) << session;
    EXPECT_EQ(pairs, 3) << "4 frames, consecutive pairs";
    const std::string quality = e.path().string() + "/30_correspondences/quality.csv";
    if (FileExists(quality)) {
      EXPECT_NEAR(std::stod((*ours)[7]), PrecisionAfterThreeFilters(quality), 5e-5) << session;
    } else {
      EXPECT_EQ((*ours)[7], "-") << session << " has no reference poses";
    }
    // A picture of the session beside the table, linking to its report page.
    const std::string link = "(paper_far/" + session + "/report/index.html)";
    const size_t at = readme.find(link);
    ASSERT_NE(at, std::string::npos) << session << "\n" << readme;
    const size_t img = readme.rfind("](paper_far/" + session + "/report/pair_", at);
    ASSERT_NE(img, std::string::npos) << readme;
    const std::string file = readme.substr(img + 2, readme.find(')', img) - img - 2);
    EXPECT_TRUE(FileExists(d / ("r/" + file))) << file;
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
    // Seconds to two decimals, not the manifest's 36.954515911000001.
    const std::string secs = (*ours)[7];
    ASSERT_NE(secs.find('.'), std::string::npos) << secs;
    EXPECT_EQ(secs.size() - secs.find('.'), 3u) << secs;
    EXPECT_NEAR(std::stod(secs), ReadManifest(refined).timings_s.at("total"), 0.0051) << session;
    EXPECT_NE(readme.find("](slam6d_stationary/" + session + "/report/trajectory_top.png)"), std::string::npos)
        << "the top view beside the slam6d table\n"
        << readme;
  }
  EXPECT_EQ(sessions, 1);
}

// A benchmark experiment (config/experiments/zhuang_places.yaml names the program and its arguments):
// its tables land in the README under the seed's heading, the paper's figures in their last column.
TEST(Reproduce, ABenchmarkExperimentPutsItsTablesBesideThePapersFigures) {
  testing::TempDir d;
  const std::string build = fs::path(testing::BinPath("recon")).parent_path().parent_path().string();
  std::string out;
  const int rc = testing::RunCommand(
      "REPRODUCE_EXPERIMENTS=zhuang_places REPRODUCE_BENCH_ARGS='--rooms 3' REPRODUCE_OUT=" + (d / "r") + " bash " +
          std::string(RECON_SOURCE_DIR) + "/benchmarks/accuracy/reproduce.sh " + build + " 2 2>&1",
      &out);
  ASSERT_EQ(rc, 0) << out;
  const std::string readme = ReadFileToString(d / "r/README.md");
  EXPECT_NE(readme.find("## Laser place recognition (seed 004): zhuang_places"), std::string::npos) << readme;
  EXPECT_NE(readme.find("/bench/retrieval_places --sizes 30 --rooms 3`"), std::string::npos) << readme;
  EXPECT_EQ(readme.find("## Correspondence refinement"), std::string::npos) << "a table not asked for\n" << readme;
  const auto rows = TableRows(readme);
  const std::pair<const char*, const char*> published[] = {
      {"1 person at 4.0 m", "92.24 %"}, {"3 persons at 1.5-4 m", "91.12 %"}, {"translation 0.8 m", "safe up to 0.8 m"}};
  for (const auto& [query, paper] : published) {
    const auto* row = FindRow(rows, query, "3");
    ASSERT_NE(row, nullptr) << query << "\n" << readme;
    ASSERT_EQ(row->size(), 11u) << query;
    EXPECT_EQ(row->back(), paper) << query;
    const double recognised = std::stod((*row)[2]);
    EXPECT_GE(recognised, 0.0) << query;
    EXPECT_LE(recognised, 100.0) << query;
  }
}

}  // namespace
}  // namespace recon
