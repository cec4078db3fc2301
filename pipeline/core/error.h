// Typed errors and process exit codes (DESIGN.md "The contract").
//
// Bugs abort (RECON_CHECK). Bad input, config or I/O throws one of the errors below carrying the
// path, or the YAML key path and line, so the message alone tells a user what to fix.
#pragma once

#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>

namespace recon {

enum ExitCode : int {
  kExitOk = 0,           // ok, or everything up to date
  kExitStageFailed = 1,  // a stage ran and failed
  kExitUsage = 2,        // bad command line or job file
  kExitBadInput = 3,     // missing or corrupt input data
};

// Base of all expected failures; exit_code() says how a CLI should exit.
class ReconError : public std::runtime_error {
 public:
  explicit ReconError(const std::string& what, int exit_code) : std::runtime_error(what), exit_code_(exit_code) {}
  int exit_code() const { return exit_code_; }

 private:
  int exit_code_;
};

// A job file or command-line problem: names the key path (e.g. "stages.extract_frames.stride"),
// the file and the 1-based line where known.
class ConfigError : public ReconError {
 public:
  ConfigError(const std::string& message, const std::string& key = "", const std::string& file = "", int line = 0)
      : ReconError(Format(message, key, file, line), kExitUsage),
        message_(message),
        key_(key),
        file_(file),
        line_(line) {}
  const std::string& message() const { return message_; }  // without file, line and key
  const std::string& key() const { return key_; }
  const std::string& file() const { return file_; }
  int line() const { return line_; }

 private:
  static std::string Format(const std::string& m, const std::string& key, const std::string& file, int line) {
    std::string s;
    if (!file.empty()) s += file + (line > 0 ? ":" + std::to_string(line) : "") + ": ";
    if (!key.empty()) s += "key '" + key + "': ";
    return s + m;
  }
  std::string message_, key_, file_;
  int line_;
};

// An error about one file: "path: reason".
class PathError : public ReconError {
 public:
  PathError(const std::string& path, const std::string& reason, int exit_code)
      : ReconError(path + ": " + reason, exit_code), path_(path), reason_(reason) {}
  const std::string& path() const { return path_; }
  const std::string& reason() const { return reason_; }

 private:
  std::string path_, reason_;
};

// Missing, unreadable, truncated or corrupt input; names the file and the reason.
class InputError : public PathError {
 public:
  InputError(const std::string& path, const std::string& reason) : PathError(path, reason, kExitBadInput) {}
};

// A write that failed (disk full, read-only workspace, no permission): the input was fine, so it
// is not InputError. Names the path and the system's reason (strerror); exits 1 like a failed stage.
class OutputError : public PathError {
 public:
  OutputError(const std::string& path, const std::string& reason) : PathError(path, reason, kExitStageFailed) {}
};

}  // namespace recon

// Programming errors (broken invariants) abort with file and line; never used for bad input.
#define RECON_CHECK(cond)                                                           \
  do {                                                                              \
    if (!(cond)) {                                                                  \
      std::fprintf(stderr, "%s:%d: check failed: %s\n", __FILE__, __LINE__, #cond); \
      std::abort();                                                                 \
    }                                                                               \
  } while (0)
