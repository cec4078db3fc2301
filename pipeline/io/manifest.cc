#include "pipeline/io/manifest.h"

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include <Eigen/Core>
#include <opencv2/core/version.hpp>

#include <cstdio>
#include <ctime>
#include <sstream>

#include "pipeline/core/error.h"
#include "pipeline/io/file_util.h"

namespace recon {

std::string CanonicalManifestText(const Manifest& m) {
  std::ostringstream s;
  s << "stage=" << m.stage << "\nproducer_version=" << m.producer_version << "\nconfig_hash=" << m.config_hash << "\n";
  for (const auto& [k, v] : m.inputs) s << "input:" << k << "=" << v << "\n";
  for (const auto& [k, v] : m.outputs) s << "output:" << k << "=" << v << "\n";
  for (const auto& [k, v] : m.counts) s << "count:" << k << "=" << v << "\n";
  return s.str();  // timings and creation time vary run to run: not part of the digest
}

// RECON_CERES_VERSION / RECON_PCL_VERSION come from CMake's find_package (CMakeLists.txt), so
// this file needs neither library's headers.
#ifndef RECON_CERES_VERSION
#define RECON_CERES_VERSION "unknown"
#endif
#ifndef RECON_PCL_VERSION
#define RECON_PCL_VERSION "none"
#endif
std::map<std::string, std::string> ToolVersions() {
  const std::string eigen = std::to_string(EIGEN_WORLD_VERSION) + "." + std::to_string(EIGEN_MAJOR_VERSION) + "." +
                            std::to_string(EIGEN_MINOR_VERSION);
#if defined(__clang__)
  const std::string compiler = "clang " __clang_version__;
#elif defined(__GNUC__)
  const std::string compiler = "gcc " __VERSION__;
#else
  const std::string compiler = "unknown";
#endif
  return {{"opencv", CV_VERSION},
          {"eigen", eigen},
          {"ceres", RECON_CERES_VERSION},
          {"pcl", RECON_PCL_VERSION},
          {"compiler", compiler}};
}

static std::string UtcNow() {
  std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

void WriteManifest(const std::string& dir, Manifest* m) {
  m->digest = Sha256Hex(CanonicalManifestText(*m));
  if (m->created_utc.empty()) m->created_utc = UtcNow();
  YAML::Emitter e;
  e << YAML::BeginMap;
  e << YAML::Key << "stage" << YAML::Value << m->stage;
  e << YAML::Key << "producer_version" << YAML::Value << m->producer_version;
  e << YAML::Key << "config_hash" << YAML::Value << m->config_hash;
  e << YAML::Key << "created_utc" << YAML::Value << m->created_utc;
  e << YAML::Key << "digest" << YAML::Value << m->digest;
  e << YAML::Key << "counts" << YAML::Value << YAML::BeginMap;
  for (const auto& [k, v] : m->counts) e << YAML::Key << k << YAML::Value << v;
  e << YAML::EndMap;
  e << YAML::Key << "timings_s" << YAML::Value << YAML::BeginMap;
  // Microseconds are plenty for stage timings (yaml-cpp would print 17 digits of clock noise).
  for (const auto& [k, v] : m->timings_s) e << YAML::Key << k << YAML::Value << fmt::format("{:.6f}", v);
  e << YAML::EndMap;
  e << YAML::Key << "inputs" << YAML::Value << YAML::BeginMap;
  for (const auto& [k, v] : m->inputs) e << YAML::Key << k << YAML::Value << v;
  e << YAML::EndMap;
  e << YAML::Key << "outputs" << YAML::Value << YAML::BeginMap;
  for (const auto& [k, v] : m->outputs) e << YAML::Key << k << YAML::Value << v;
  e << YAML::EndMap;
  if (!m->options_yaml.empty()) e << YAML::Key << "options" << YAML::Value << YAML::Load(m->options_yaml);
  if (!m->tools.empty()) {
    e << YAML::Key << "tools" << YAML::Value << YAML::BeginMap;
    for (const auto& [k, v] : m->tools) e << YAML::Key << k << YAML::Value << v;
    e << YAML::EndMap;
  }
  e << YAML::EndMap;
  WriteFileAtomic(JoinPath(dir, kManifestName), std::string(e.c_str()) + "\n");
}

Manifest ReadManifest(const std::string& dir) {
  const std::string path = JoinPath(dir, kManifestName);
  if (!FileExists(path)) throw InputError(path, "missing (the stage never completed here)");
  Manifest m;
  try {
    const YAML::Node n = YAML::LoadFile(path);
    m.stage = n["stage"].as<std::string>();
    m.producer_version = n["producer_version"].as<std::string>();
    m.config_hash = n["config_hash"].as<std::string>();
    m.created_utc = n["created_utc"] ? n["created_utc"].as<std::string>() : "";
    m.digest = n["digest"].as<std::string>();
    for (const auto& kv : n["counts"]) m.counts[kv.first.as<std::string>()] = kv.second.as<int64_t>();
    for (const auto& kv : n["timings_s"]) m.timings_s[kv.first.as<std::string>()] = kv.second.as<double>();
    for (const auto& kv : n["inputs"]) m.inputs[kv.first.as<std::string>()] = kv.second.as<std::string>();
    for (const auto& kv : n["outputs"]) m.outputs[kv.first.as<std::string>()] = kv.second.as<std::string>();
    if (n["options"]) m.options_yaml = YAML::Dump(n["options"]);
    for (const auto& kv : n["tools"]) m.tools[kv.first.as<std::string>()] = kv.second.as<std::string>();
  } catch (const YAML::Exception& e) {
    throw InputError(path, std::string("corrupt manifest: ") + e.what());
  }
  const std::string expect = Sha256Hex(CanonicalManifestText(m));
  if (expect != m.digest)
    throw InputError(path, "corrupt manifest: recorded digest " + m.digest.substr(0, 12) +
                               "... does not match its content (" + expect.substr(0, 12) + "...); edited by hand?");
  return m;
}

const char* ToString(Freshness f) {
  switch (f) {
    case Freshness::kUpToDate:
      return "up to date";
    case Freshness::kStale:
      return "stale";
    case Freshness::kMissing:
      return "missing";
  }
  return "?";
}

FreshnessReport CheckFreshness(const std::string& dir, const std::string& producer_version,
                               const std::string& config_hash, const std::map<std::string, std::string>& inputs,
                               bool verify_output_content) {
  FreshnessReport r;
  if (!FileExists(JoinPath(dir, kManifestName))) {
    r.state = Freshness::kMissing;
    r.reason = "no manifest (never run, or interrupted)";
    return r;
  }
  r.state = Freshness::kStale;
  Manifest m;
  try {
    m = ReadManifest(dir);
  } catch (const InputError& e) {
    r.reason = e.reason();
    return r;
  }
  if (m.producer_version != producer_version) {
    r.reason = "producer version changed (" + m.producer_version + " -> " + producer_version + ")";
    return r;
  }
  if (m.config_hash != config_hash) {
    r.reason = "configuration changed";
    return r;
  }
  for (const auto& [name, digest] : inputs) {
    auto it = m.inputs.find(name);
    if (it == m.inputs.end() || it->second != digest) {
      r.reason = "input '" + name + "' changed";
      return r;
    }
  }
  if (m.inputs.size() != inputs.size()) {
    r.reason = "set of inputs changed";
    return r;
  }
  for (const auto& [file, digest] : m.outputs) {
    const std::string p = JoinPath(dir, file);
    if (!FileExists(p)) {
      r.reason = "output '" + file + "' missing";
      return r;
    }
    if (verify_output_content && Sha256File(p) != digest) {
      r.reason = "output '" + file + "' modified";
      return r;
    }
  }
  r.state = Freshness::kUpToDate;
  return r;
}

}  // namespace recon
