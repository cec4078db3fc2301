// Stage manifests: <stage folder>/manifest.yaml, written last (atomically), so its presence
// means the folder is complete (DESIGN.md "Workspace").
//
// A manifest records what produced the folder: the stage, the producer version, the hash of the
// stage's resolved configuration, the digests of its inputs (upstream manifests' digests, or a
// fingerprint of the source files), the outputs with their SHA-256, counts and timings. Its own
// `digest` is the SHA-256 of its canonical content; downstream stages use it as their input
// digest, and a hand-edited or corrupted manifest fails that check.
#pragma once

#include <cstdint>
#include <map>
#include <string>

namespace recon {

struct Manifest {
  std::string stage;                           // e.g. "extract_frames"
  std::string producer_version;                // rgbd-recon version + stage artifact schema
  std::string config_hash;                     // SHA-256 of the canonical resolved stage config
  std::map<std::string, std::string> inputs;   // input name -> digest
  std::map<std::string, std::string> outputs;  // file relative to the stage folder -> SHA-256
  std::map<std::string, int64_t> counts;       // e.g. frames, failed
  std::map<std::string, double> timings_s;     // wall-clock seconds per step
  std::string created_utc;                     // ISO 8601; not part of the digest
  // In clear for whoever reads the folder later (config_hash is what decides freshness, so neither
  // is part of the digest): the stage's resolved options (a YAML map) and the versions of the
  // libraries and compiler that made the files (ToolVersions()).
  std::string options_yaml;
  std::map<std::string, std::string> tools;
  std::string digest;  // filled by Write/Read
};

constexpr const char* kManifestName = "manifest.yaml";

// opencv, eigen, ceres, pcl ("none" when built without), compiler: the versions this build uses.
std::map<std::string, std::string> ToolVersions();

// Computes manifest->digest and writes <dir>/manifest.yaml atomically. Throws OutputError.
void WriteManifest(const std::string& dir, Manifest* manifest);
// Reads and verifies <dir>/manifest.yaml. Throws InputError(path, reason) when missing,
// unparsable, or when the recorded digest does not match the content.
Manifest ReadManifest(const std::string& dir);
// Canonical text the digest is computed over (sorted maps, fixed number format).
std::string CanonicalManifestText(const Manifest& m);

enum class Freshness { kUpToDate, kStale, kMissing };
const char* ToString(Freshness f);
struct FreshnessReport {
  Freshness state = Freshness::kMissing;
  std::string reason;  // empty when up to date; otherwise what differs
};

// Up-to-date check shared by every stage: manifest present and valid, same producer version,
// same config hash, same input digests, and every listed output present with its recorded size
// unchanged when check_outputs (content is re-hashed only when verify_output_content).
FreshnessReport CheckFreshness(const std::string& dir, const std::string& producer_version,
                               const std::string& config_hash, const std::map<std::string, std::string>& inputs,
                               bool verify_output_content = false);

}  // namespace recon
