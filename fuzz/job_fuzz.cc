// libFuzzer target: the job loader (pipeline/config/job.h) on arbitrary text, with one --set.
// Every outcome but a ConfigError / YAML exception is a finding.
#include <yaml-cpp/yaml.h>

#include <cstddef>
#include <cstdint>
#include <string>

#include "pipeline/config/job.h"
#include "pipeline/core/error.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  const std::vector<std::string> stages = {"extract_frames", "cache_features", "filter_correspondences",
                                           "align_pairs",    "refine_bundle",  "fuse_map"};
  try {
    recon::LoadJobFromString(text, "/nonexistent/job.yaml", {}, stages);
  } catch (const recon::ReconError&) {
  } catch (const YAML::Exception&) {
  }
  // The same text as a --set value.
  try {
    YAML::Node root = YAML::Load("job: {}");
    recon::ApplyOverride(&root, "job.name=" + text);
  } catch (const recon::ReconError&) {
  } catch (const YAML::Exception&) {
  }
  return 0;
}
