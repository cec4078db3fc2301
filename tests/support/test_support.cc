#include "tests/support/test_support.h"

#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace recon::testing {
namespace fs = std::filesystem;

TempDir::TempDir() {
  const char* base = std::getenv("TMPDIR");
  std::string tmpl = std::string(base && *base ? base : "/tmp") + "/recon_test_XXXXXX";
  std::vector<char> buf(tmpl.begin(), tmpl.end());
  buf.push_back('\0');
  if (!mkdtemp(buf.data())) throw std::runtime_error("mkdtemp failed for " + tmpl);
  path_ = buf.data();
}

TempDir::~TempDir() {
  const char* keep = std::getenv("RECON_KEEP_TEST_DIRS");
  if (keep && std::string(keep) == "1") return;
  std::error_code ec;
  fs::remove_all(path_, ec);
}

std::string SharedDataset(const std::string& name) {
#ifdef RECON_SHARED_DATA
  const std::string p = std::string(RECON_SHARED_DATA) + "/" + name;
  std::error_code ec;
  if (fs::is_directory(p, ec)) return fs::canonical(p).string();
#endif
  return "";
}

void WriteText(const std::string& path, const std::string& text) {
  fs::create_directories(fs::path(path).parent_path());
  std::ofstream out(path, std::ios::binary);
  out << text;
}

std::string ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

int RunCommand(const std::string& command, std::string* output) {
  const std::string cmd = command + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return -1;
  std::array<char, 4096> buf;
  std::string out;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) out.append(buf.data(), n);
  const int status = pclose(p);
  if (output) *output = out;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string BinPath(const std::string& name) {
#ifdef RECON_BIN_DIR
  return std::string(RECON_BIN_DIR) + "/" + name;
#else
  return name;
#endif
}

int RunRecon(const std::string& args, std::string* output) { return RunCommand(BinPath("recon") + " " + args, output); }

double AteRmseFromJson(const std::string& metrics_json, const std::string& which) {
  const size_t at = which.empty() ? 0 : metrics_json.find("\"" + which + "\"");
  EXPECT_NE(at, std::string::npos) << which;
  if (at == std::string::npos) return std::nan("");
  const size_t rmse = metrics_json.find("\"rmse\"", metrics_json.find("\"ate\"", at));
  EXPECT_NE(rmse, std::string::npos);
  if (rmse == std::string::npos) return std::nan("");
  return std::stod(metrics_json.substr(metrics_json.find(':', rmse) + 1));
}

std::string WriteSyntheticJob(const TempDir& d, const std::string& synthetic, const std::string& stages,
                              const std::string& session_keys) {
  const std::string job = d / "job.yaml";
  WriteText(job,
            "schema_version: 1\njob: {workspace: ws, threads: 2}\nsessions:\n  - name: s\n    source: synthetic\n"
            "    synthetic: " +
                synthetic + "\n" + (session_keys.empty() ? "" : "    " + session_keys + "\n") +
                (stages.empty() ? "" : "stages:\n" + stages));
  return job;
}

}  // namespace recon::testing
