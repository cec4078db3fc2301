// Helpers shared by tests: fresh temporary folders, the shared real data, running executables.
#pragma once

#include <gtest/gtest.h>

#include <string>
#include <vector>

namespace recon::testing {

// A fresh folder under $TMPDIR (or /tmp), removed when the object goes out of scope unless the
// environment sets RECON_KEEP_TEST_DIRS=1.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  const std::string& path() const { return path_; }
  std::string operator/(const std::string& rel) const { return path_ + "/" + rel; }

 private:
  std::string path_;
};

// Absolute path of a folder in ../shared/data, or "" when absent.
std::string SharedDataset(const std::string& name);
void WriteText(const std::string& path, const std::string& text);
std::string ReadText(const std::string& path);
// ATE translation RMSE (m) from a metrics.json: of the section `which` ("odometry", "pose_graph",
// "final" in refine_bundle's) or, with which empty, the first "ate" (align_pairs'). Fails the test
// and returns NaN when absent.
double AteRmseFromJson(const std::string& metrics_json, const std::string& which = "");
// Runs a command line through /bin/sh; returns its exit code; stdout+stderr go to *output.
int RunCommand(const std::string& command, std::string* output);
// Path of an executable in build/bin.
std::string BinPath(const std::string& name);
// Runs `recon <args>` (build/bin/recon); returns its exit code, output in *output.
int RunRecon(const std::string& args, std::string* output);
// Writes <dir>/job.yaml: workspace <dir>/ws, 2 threads, one synthetic session "s" with the given
// `synthetic:` flow map, (optional) the given YAML lines under `stages:` and further keys of the
// session (e.g. "sensor_noise: {...}"). Returns its path.
std::string WriteSyntheticJob(const TempDir& dir, const std::string& synthetic, const std::string& stages = "",
                              const std::string& session_keys = "");

}  // namespace recon::testing

// Skips the test with a visible line when a shared real data set is missing.
#define RECON_REQUIRE_DATASET(var, name)                         \
  const std::string var = ::recon::testing::SharedDataset(name); \
  if (var.empty()) GTEST_SKIP() << "SKIPPED: ../shared/data/" << name << " not found"
