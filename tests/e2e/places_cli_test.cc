// `recon places build` and `recon places query` on a small synthetic laser job: two rooms of two
// spots each as the database, the same rooms scanned again (new noise, a person walking) as the
// queries. Checked against the ground truth: every query finds its own room (the spot or the
// other one, 0.5 m away: the same place within the paper's 0.8 m tolerance), the rooms never
// match each other, the files of the contract are there.
#include <gtest/gtest.h>

#include <sstream>

#include "pipeline/io/file_util.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

std::vector<std::vector<std::string>> ReadTsv(const std::string& path) {
  std::vector<std::vector<std::string>> rows;
  std::istringstream in(ReadFileToString(path));
  for (std::string line; std::getline(in, line);) {
    std::vector<std::string> row;
    std::istringstream ls(line);
    for (std::string cell; std::getline(ls, cell, '\t');) row.push_back(cell);
    rows.push_back(row);
  }
  return rows;
}

TEST(PlacesCli, BuildAndQueryAgainstGroundTruth) {
  testing::TempDir d;
  const std::string job = d / "job.yaml";
  std::string text = "schema_version: 1\njob: {workspace: ws}\nsessions:\n";
  for (const char* room : {"a", "b"}) {
    const std::string seed = room[0] == 'a' ? "3" : "8";
    const std::string syn = "    synthetic: {preset: far, seed: " + seed +
                            ", trajectory: trail, num_frames: 2, step_m: 0.5, step_deg: 0}\n";
    text += std::string("  - name: room_") + room + "\n    source: synthetic_laser\n" + syn +
            "    synthetic_laser: {sensor: tilting_2d, seed: 1}\n";
    text += std::string("  - name: again_") + room + "\n    source: synthetic_laser\n" + syn +
            "    synthetic_laser: {sensor: tilting_2d, seed: 2, people: 1}\n";
  }
  testing::WriteText(job, text);
  std::string out;
  const std::string recon = testing::BinPath("recon");
  ASSERT_EQ(testing::RunCommand(
                recon + " places build " + job + " --db " + (d / "db") + " --session room_a --session room_b", &out),
            0)
      << out;
  EXPECT_NE(out.find("4 scenes"), std::string::npos) << out;
  EXPECT_TRUE(FileExists(d / "db/places.db"));
  EXPECT_EQ(ReadTsv(d / "db/scenes.tsv").size(), 5u);
  ASSERT_EQ(testing::RunCommand(recon + " places query " + job + " --db " + (d / "db") + " --out " + (d / "q") +
                                    " --session again_a --session again_b --same-world room_a=again_a"
                                    " --same-world room_b=again_b --truth-radius-m 0.6",
                                &out),
            0)
      << out;
  const auto rows = ReadTsv(d / "q/queries.tsv");
  ASSERT_EQ(rows.size(), 5u);
  EXPECT_EQ(rows[0], (std::vector<std::string>{"query_session", "query_frame", "best_session", "best_frame", "score_s",
                                               "valid_pairs", "accepted", "scenes_matched", "seconds"}));
  for (size_t i = 1; i < rows.size(); ++i) {
    const auto& r = rows[i];
    ASSERT_EQ(r.size(), 9u);
    EXPECT_EQ(r[6], "1") << "query " << r[0] << " " << r[1];
    EXPECT_EQ(r[2], "room_" + r[0].substr(6)) << "query " << r[0] << " " << r[1];  // again_x -> room_x
    EXPECT_GE(std::stod(r[4]), 0.5);
    EXPECT_GE(std::stoi(r[7]), 1);
  }
  const std::string summary = ReadFileToString(d / "q/summary.yaml");
  EXPECT_NE(summary.find("recognition_rate: 1.0000"), std::string::npos) << summary;
  EXPECT_NE(summary.find("false_acceptances: 0"), std::string::npos) << summary;
  EXPECT_GT(ReadTsv(d / "q/candidates.tsv").size(), 6u);
  // A query session in the database never matches its own frames: room_a against itself finds
  // another scene (its other spot 0.5 m away, or room_b's same spot: both rooms have the same
  // walls, only their furniture boxes differ), never the query's own session and frame.
  ASSERT_EQ(testing::RunCommand(recon + " places query " + job + " --db " + (d / "db") + " --out " + (d / "self") +
                                    " --session room_a --truth-radius-m 0.25",
                                &out),
            0)
      << out;
  for (const auto& r : ReadTsv(d / "self/queries.tsv"))
    if (r[0] == "room_a" && r[6] == "1") EXPECT_FALSE(r[2] == r[0] && r[3] == r[1]) << "frame " << r[1];
  // Errors: an unknown session is a usage error, a missing database a missing input.
  EXPECT_EQ(testing::RunCommand(recon + " places build " + job + " --db " + (d / "db") + " --session nope", &out), 2);
  EXPECT_EQ(testing::RunCommand(recon + " places query " + job + " --db " + (d / "none") + " --out " + (d / "x"), &out),
            3);
}

}  // namespace
}  // namespace recon
