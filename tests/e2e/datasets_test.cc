// Data sets by name (Makefile.datasets, scripts/fetch_dataset.sh) against a local mirror folder
// built from ../shared/data: the archive is fetched from MIRROR, checked against the catalog's
// SHA-256, unpacked with a ready job that runs; a wrong or missing SHA-256 unpacks nothing.
#include <gtest/gtest.h>

#include <filesystem>

#include "pipeline/io/file_util.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

namespace fs = std::filesystem;

// The repository's catalog with the row of `name` given this SHA-256.
std::string CatalogWith(const testing::TempDir& d, const std::string& name, const std::string& sha) {
  const std::string src = testing::ReadText(std::string(RECON_SOURCE_DIR) + "/config/datasets/catalog.tsv");
  std::string out;
  std::istringstream in(src);
  for (std::string line; std::getline(in, line);) {
    if (line.rfind(name + "\t", 0) == 0) line = line.substr(0, line.rfind('\t') + 1) + sha;
    out += line + "\n";
  }
  const std::string path = d / ("catalog_" + sha.substr(0, 8) + ".tsv");
  testing::WriteText(path, out);
  return path;
}

std::string Make(const std::string& args) {
  return "make --no-print-directory -C " + std::string(RECON_SOURCE_DIR) + " -f Makefile.datasets " + args + " 2>&1";
}

TEST(Datasets, TargetFetchesFromAMirrorChecksTheHashAndWritesAJobThatRuns) {
  RECON_REQUIRE_DATASET(desk, "tum_fr1_desk_9frames");
  testing::TempDir d;
  // The mirror: the TUM archive layout (one top folder named as the sequence).
  fs::create_directories(d / "mirror");
  fs::create_directories(d / "src");
  fs::copy(desk, d / "src/rgbd_dataset_freiburg1_desk", fs::copy_options::recursive);
  std::string out;
  ASSERT_EQ(testing::RunCommand("tar czf " + (d / "mirror/rgbd_dataset_freiburg1_desk.tgz") + " -C " + (d / "src") +
                                    " rgbd_dataset_freiburg1_desk",
                                &out),
            0)
      << out;
  ASSERT_EQ(testing::RunCommand("sha256sum " + (d / "mirror/rgbd_dataset_freiburg1_desk.tgz") + " | cut -c1-64", &out),
            0);
  const std::string sha = out.substr(0, 64);
  const std::string common = " MIRROR=" + (d / "mirror") + " DATA_DIR=" + (d / "data");

  // The repository records no SHA-256 for the real archive (not measurable here): refused.
  EXPECT_NE(testing::RunCommand(Make("tum-fr1-desk" + common), &out), 0) << out;
  EXPECT_NE(out.find("no SHA-256 recorded"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(d / "data/tum-fr1-desk")) << out;
  // A wrong SHA-256: the download is rejected and nothing is unpacked.
  std::string wrong = sha;
  wrong[0] = wrong[0] == '0' ? '1' : '0';
  EXPECT_NE(testing::RunCommand(Make("tum-fr1-desk CATALOG=" + CatalogWith(d, "tum-fr1-desk", wrong) + common), &out),
            0)
      << out;
  EXPECT_NE(out.find("SHA-256 mismatch (expected " + wrong + ", got " + sha + ")"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(d / "data/tum-fr1-desk")) << out;
  EXPECT_FALSE(fs::exists(d / "data/tum-fr1-desk.yaml")) << out;

  // SHA256= stands in for a missing value only: it cannot override the recorded right one.
  EXPECT_NE(
      testing::RunCommand(
          Make("tum-fr1-desk CATALOG=" + CatalogWith(d, "tum-fr1-desk", sha) + " SHA256=" + wrong + common), &out),
      0)
      << out;
  EXPECT_NE(out.find("differs from the value recorded"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(d / "data/tum-fr1-desk")) << out;

  // The right one: unpacked, a job with the session, and the job runs.
  ASSERT_EQ(testing::RunCommand(Make("tum-fr1-desk CATALOG=" + CatalogWith(d, "tum-fr1-desk", sha) + common), &out), 0)
      << out;
  EXPECT_TRUE(FileExists(d / "data/tum-fr1-desk/rgbd_dataset_freiburg1_desk/rgb.txt")) << out;
  const std::string job = testing::ReadText(d / "data/tum-fr1-desk.yaml");
  EXPECT_NE(job.find("source: tum, path: tum-fr1-desk/rgbd_dataset_freiburg1_desk"), std::string::npos) << job;
  ASSERT_EQ(testing::RunRecon("run " + (d / "data/tum-fr1-desk.yaml") + " --until extract_frames --quiet", &out), 0)
      << out;
  EXPECT_TRUE(FileExists(d / "workspace/tum-fr1-desk/tum_fr1_desk_rgbd_dataset_freiburg1_desk/10_frames/manifest.yaml"))
      << out;
}

// The 3DTK example scans: the GitHub archive of the commit the shared copy came from (top folder
// 3DTK-<commit>/, scans in dat/), rebuilt from ../shared/data; the job's session is a uos one and
// extract_frames reads its scans.
TEST(Datasets, LaserScansFromAMirrorGiveAUosJobThatRuns) {
  RECON_REQUIRE_DATASET(scans, "3dtk_slam6d_example_scans");
  testing::TempDir d;
  const std::string commit = "4cc29d4c69e773703de9c569907b79526f3aa4b1";
  fs::create_directories(d / "mirror");
  fs::create_directories(d / ("src/3DTK-" + commit + "/dat"));
  for (const auto& e : fs::directory_iterator(scans))
    if (e.path().filename().string().rfind("scan", 0) == 0)
      fs::copy(e.path(), d / ("src/3DTK-" + commit + "/dat/" + e.path().filename().string()));
  std::string out;
  ASSERT_EQ(testing::RunCommand(
                "tar czf " + (d / ("mirror/" + commit + ".tar.gz")) + " -C " + (d / "src") + " 3DTK-" + commit, &out),
            0)
      << out;
  ASSERT_EQ(testing::RunCommand("sha256sum " + (d / ("mirror/" + commit + ".tar.gz")) + " | cut -c1-64", &out), 0);
  const std::string sha = out.substr(0, 64);
  ASSERT_EQ(testing::RunCommand(Make("3dtk-example-scans CATALOG=" + CatalogWith(d, "3dtk-example-scans", sha) +
                                     " MIRROR=" + (d / "mirror") + " DATA_DIR=" + (d / "data")),
                                &out),
            0)
      << out;
  const std::string job = testing::ReadText(d / "data/3dtk-example-scans.yaml");
  EXPECT_NE(job.find("source: uos, path: 3dtk-example-scans/3DTK-" + commit + "/dat}"), std::string::npos) << job;
  EXPECT_NE(job.find("SHA-256 " + sha), std::string::npos) << job;
  ASSERT_EQ(testing::RunRecon("run " + (d / "data/3dtk-example-scans.yaml") + " --until extract_frames --quiet", &out),
            0)
      << out;
  const std::string session = "3dtk_example_scans_3DTK_" + commit + "_dat";
  EXPECT_TRUE(FileExists(d / ("workspace/3dtk-example-scans/" + session + "/10_frames/manifest.yaml"))) << out << "\n"
                                                                                                        << job;
}

}  // namespace
}  // namespace recon
