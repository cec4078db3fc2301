// The camera key depth_registration (issue 19): none by default; estimated in a camera map alone (the
// camera then stays from the source) or beside full intrinsics; a bad value names the key; the resolved
// job carries it.
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <filesystem>

#include "pipeline/config/job.h"
#include "pipeline/core/error.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

JobSpec Load(const testing::TempDir& dir, const std::string& camera) {
  std::filesystem::create_directories(dir / "seq");
  return LoadJobFromString(
      "schema_version: 1\njob: {workspace: ws}\nsessions:\n  - name: k\n    source: sevenscenes\n"
      "    path: seq\n" +
          camera + "stages: {}\n",
      dir / "job.yaml", {}, {"extract_frames"});
}

TEST(DepthRegistrationJob, ReadsTheKey) {
  testing::TempDir dir;
  EXPECT_EQ(Load(dir, "").sessions[0].camera.depth_registration, "none");
  const SessionSpec alone = Load(dir, "    camera: {depth_registration: estimated}\n").sessions[0];
  EXPECT_EQ(alone.camera.depth_registration, "estimated");
  EXPECT_TRUE(alone.camera.from_source);
  const SessionSpec full =
      Load(dir,
           "    camera: {fx: 585, fy: 585, cx: 320, cy: 240, width: 640, height: 480, depth_registration: estimated}\n")
          .sessions[0];
  EXPECT_EQ(full.camera.depth_registration, "estimated");
  EXPECT_FALSE(full.camera.from_source);
  EXPECT_EQ(full.camera.intrinsics.fx, 585);
  // The resolved job keeps it (both forms).
  for (const JobSpec& job : {Load(dir, "    camera: {depth_registration: estimated}\n"),
                             Load(dir,
                                  "    camera: {fx: 585, fy: 585, cx: 320, cy: 240, width: 640, height: 480, "
                                  "depth_registration: estimated}\n")}) {
    YAML::Emitter e;
    e << YAML::BeginMap;
    EmitJobHead(&e, job);
    e << YAML::EndMap;
    const YAML::Node y = YAML::Load(e.c_str());
    EXPECT_EQ(y["sessions"][0]["camera"]["depth_registration"].as<std::string>(), "estimated") << e.c_str();
  }
}

TEST(DepthRegistrationJob, BadValueNamesTheKey) {
  testing::TempDir dir;
  try {
    Load(dir, "    camera: {depth_registration: guessed}\n");
    ADD_FAILURE() << "no error";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "sessions.k.camera.depth_registration") << e.what();
  }
}

}  // namespace
}  // namespace recon
