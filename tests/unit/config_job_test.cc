// Job parsing: good jobs resolve as documented; bad jobs fail with the key path, file, line and
// a useful message.
#include <gtest/gtest.h>

#include "pipeline/config/job.h"
#include "pipeline/core/error.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

const std::vector<std::string> kStages = {"extract_frames", "cache_features", "filter_correspondences",
                                          "align_pairs",    "refine_bundle",  "fuse_map"};

struct Fixture : public ::testing::Test {
  testing::TempDir dir;
  std::string job_path;
  void SetUp() override {
    testing::WriteText(dir / "data/seq/rgb.txt", "# rgb\n");
    job_path = dir / "jobs/job.yaml";
  }
  JobSpec Load(const std::string& text, const std::vector<std::string>& sets = {}) {
    testing::WriteText(job_path, text);
    return LoadJob(job_path, sets, kStages);
  }
  // Loads and expects a ConfigError; returns it.
  ConfigError Fail(const std::string& text, const std::vector<std::string>& sets = {}) {
    testing::WriteText(job_path, text);
    try {
      LoadJob(job_path, sets, kStages);
    } catch (const ConfigError& e) {
      return e;
    }
    ADD_FAILURE() << "job loaded without error:\n" << text;
    return ConfigError("none");
  }
};

const char* kGood = R"(schema_version: 1
job:
  name: t
  workspace: ../ws
  threads: 2
  seed: 7
sessions:
  - name: seq
    source: tum
    path: ../data/seq
    depth_scale: 5000
    frames: {first: 2, last: 10, stride: 2}
    sensor_timing: {colour_readout_s: 0.03}
  - name: syn
    source: synthetic
    synthetic: {preset: near}
stages:
  extract_frames: {max_frames: 3}
)";

TEST_F(Fixture, GoodJobResolvesPathsAndDefaults) {
  const JobSpec job = Load(kGood);
  EXPECT_EQ(job.job.name, "t");
  EXPECT_EQ(job.job.threads, 2);
  EXPECT_EQ(job.job.seed, 7);
  EXPECT_EQ(job.job.workspace, dir / "ws");  // relative to the job file's folder
  ASSERT_EQ(job.sessions.size(), 2u);
  EXPECT_EQ(job.sessions[0].path, dir / "data/seq");
  EXPECT_EQ(job.sessions[0].frames.first, 2);
  EXPECT_EQ(job.sessions[0].frames.stride, 2);
  EXPECT_TRUE(job.sessions[0].camera.from_source);
  EXPECT_EQ(job.sessions[0].sensor_timing.colour_readout_s, 0.03);
  EXPECT_EQ(job.sessions[0].sensor_timing.depth_readout_s, 0.0);  // default: global shutter
  EXPECT_EQ(job.sessions[1].sensor_timing.colour_readout_s, 0.0);
  EXPECT_EQ(job.sessions[1].path, dir / "ws/syn/00_source");  // synthetic default
  EXPECT_TRUE(job.StageNode("extract_frames").IsMap());
  EXPECT_TRUE(job.StageNode("fuse_map").IsNull());
  EXPECT_EQ(job.SessionDir(job.sessions[0]), dir / "ws/seq");
}

TEST_F(Fixture, OverridesApplyBeforeChecks) {
  const JobSpec job = Load(kGood, {"job.threads=1", "sessions.seq.frames.stride=3", "stages.fuse_map.voxel_m=0.02"});
  EXPECT_EQ(job.job.threads, 1);
  EXPECT_EQ(job.sessions[0].frames.stride, 3);
  EXPECT_EQ(job.StageNode("fuse_map")["voxel_m"].as<double>(), 0.02);
  const ConfigError e = Fail(kGood, {"job.threads=-1"});
  EXPECT_EQ(e.key(), "job.threads");
  EXPECT_EQ(e.file(), "--set job.threads=-1");
  EXPECT_NE(std::string(e.what()).find(">= 0"), std::string::npos) << e.what();
  const ConfigError e2 = Fail(kGood, {"sessions.nosuch.path=x"});
  EXPECT_EQ(e2.file(), "--set");
  EXPECT_NE(std::string(e2.what()).find("no session named 'nosuch'"), std::string::npos);
  const ConfigError e3 = Fail(kGood, {"job.threads"});
  EXPECT_NE(std::string(e3.what()).find("key.path=value"), std::string::npos);
}

TEST_F(Fixture, ExplicitCameraAndOptionalSession) {
  const JobSpec job = Load(R"(schema_version: 1
sessions:
  - name: a
    source: tum
    path: ../data/seq
    camera: {fx: 500, fy: 501, cx: 320, cy: 240, width: 640, height: 480, distortion: [0.1, 0, 0, 0, 0]}
  - name: gone
    source: tum
    path: ../data/missing
    optional: true
)");
  ASSERT_EQ(job.sessions.size(), 1u);
  EXPECT_FALSE(job.sessions[0].camera.from_source);
  EXPECT_DOUBLE_EQ(job.sessions[0].camera.intrinsics.fy, 501);
  EXPECT_DOUBLE_EQ(job.sessions[0].camera.intrinsics.distortion[0], 0.1);
  ASSERT_EQ(job.skipped_sessions.size(), 1u);
  EXPECT_NE(job.skipped_sessions[0].find("gone"), std::string::npos);
}

struct BadCase {
  const char* what;
  std::string text;
  std::string key;      // expected key path
  int line;             // expected line (0 = don't check)
  std::string message;  // substring of the message
};

TEST_F(Fixture, BadJobsNameKeyLineAndReason) {
  const std::string head = "schema_version: 1\nsessions:\n  - name: seq\n    source: tum\n    path: ../data/seq\n";
  const std::vector<BadCase> cases = {
      {"unknown top-level key", "schema_version: 1\njobb: {}\nsessions: []\n", "jobb", 2, "did you mean 'job'"},
      {"unknown job key", "schema_version: 1\njob:\n  threds: 2\n" + head.substr(18), "job.threds", 3,
       "did you mean 'threads'"},
      {"wrong type", "schema_version: 1\njob:\n  threads: many\n" + head.substr(18), "job.threads", 3,
       "expected an integer, got 'many'"},
      {"missing session path", "schema_version: 1\nsessions:\n  - name: seq\n    source: tum\n", "sessions.seq.path", 3,
       "missing"},
      {"bad enum", "schema_version: 1\nsessions:\n  - {name: s, source: tumm, path: ../data/seq}\n",
       "sessions.s.source", 3, "did you mean 'tum'"},
      {"negative stride", head + "    frames: {stride: -2}\n", "sessions.seq.frames.stride", 6, "must be >= 1, got -2"},
      {"negative readout", head + "    sensor_timing: {colour_readout_s: -0.01}\n",
       "sessions.seq.sensor_timing.colour_readout_s", 6, "must be >= 0"},
      {"readout not a number", head + "    sensor_timing: {depth_readout_s: fast}\n",
       "sessions.seq.sensor_timing.depth_readout_s", 6, "expected a finite number"},
      {"duplicate session names", head + "  - {name: seq, source: tum, path: ../data/seq}\n", "sessions[1].name", 6,
       "duplicate session name 'seq'"},
      {"escaping session name", "schema_version: 1\nsessions:\n  - {name: ../evil, source: tum, path: ../data/seq}\n",
       "sessions[0].name", 3, "not a plain folder name"},
      {"slash in session name", "schema_version: 1\nsessions:\n  - {name: a/b, source: tum, path: ../data/seq}\n",
       "sessions[0].name", 3, "no '/'"},
      {"unknown stage", head + "stages:\n  extract_frame: {}\n", "stages.extract_frame", 7,
       "did you mean 'extract_frames'"},
      {"newer schema", "schema_version: 2\n" + head.substr(18), "schema_version", 1, "not supported"},
      {"no sessions", "schema_version: 1\nsessions: []\n", "sessions", 2, "non-empty list"},
      {"unknown session key", head + "    deph_scale: 5000\n", "sessions[0].deph_scale", 6,
       "did you mean 'depth_scale'"},
      {"distortion size", head + "    camera: {fx: 1, fy: 1, cx: 1, cy: 1, distortion: [1, 2]}\n",
       "sessions.seq.camera.distortion", 6, "expected 5 values"},
      {"synthetic options on a tum session", head + "    synthetic: {preset: near}\n", "sessions.seq.synthetic", 6,
       "only sessions with source: synthetic"},
      {"not YAML", "schema_version: 1\nsessions: [\n", "", 0, "not valid YAML"},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.what);
    const ConfigError e = Fail(c.text);
    EXPECT_EQ(e.key(), c.key) << e.what();
    if (c.line) {
      EXPECT_EQ(e.line(), c.line) << e.what();
    }
    EXPECT_EQ(e.file(), job_path);
    EXPECT_NE(std::string(e.what()).find(c.message), std::string::npos) << e.what();
    EXPECT_EQ(e.exit_code(), kExitUsage);
  }
}

// A session folder that is not there is missing input (exit 3), named with the job's key and line.
TEST_F(Fixture, MissingSessionFolderIsBadInput) {
  testing::WriteText(job_path, "schema_version: 1\nsessions:\n  - {name: s, source: tum, path: ../nope}\n");
  try {
    LoadJob(job_path, {}, kStages);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.exit_code(), kExitBadInput);
    EXPECT_NE(e.path().find("nope"), std::string::npos) << e.what();
    EXPECT_NE(e.reason().find("does not exist (" + job_path + ":3: key 'sessions.s.path'"), std::string::npos)
        << e.what();
  }
}

TEST_F(Fixture, MissingJobFile) {
  try {
    LoadJob(dir / "nope.yaml", {}, kStages);
    FAIL() << "no error";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("job file not found"), std::string::npos);
  }
}

}  // namespace
}  // namespace recon
