// <workspace>/<session>/run_error.txt: how the last `recon run` of a session failed, so the report
// (and a user) can tell a failed session from one never run, even when it failed before any stage
// folder existed (a missing or empty source folder). Written by the job runner when a session
// fails, removed when a later run of it succeeds. Three lines "key: value" (exit_code, stage,
// error; the message on one line).
#pragma once

#include <cstdio>
#include <cstdlib>
#include <optional>
#include <sstream>
#include <string>

#include "pipeline/io/file_util.h"

namespace recon {

inline constexpr const char* kSessionErrorName = "run_error.txt";

struct SessionError {
  int exit_code = 0;
  std::string stage;    // the stage that failed, or "" (the session failed before or between stages)
  std::string message;  // the error, or "" for a failed stage (its summary line says why)
};

inline void WriteSessionError(const std::string& session_dir, const SessionError& e) {
  std::string message = e.message;
  for (char& c : message)
    if (c == '\n' || c == '\r') c = ' ';
  WriteFileAtomic(JoinPath(session_dir, kSessionErrorName),
                  "exit_code: " + std::to_string(e.exit_code) + "\nstage: " + e.stage + "\nerror: " + message + "\n");
}

inline void RemoveSessionError(const std::string& session_dir) {
  std::remove(JoinPath(session_dir, kSessionErrorName).c_str());
}

// nullopt when the file is absent (the last run did not fail) or not in this format.
inline std::optional<SessionError> ReadSessionError(const std::string& session_dir) {
  const std::string path = JoinPath(session_dir, kSessionErrorName);
  if (!FileExists(path)) return std::nullopt;
  SessionError e;
  bool have_code = false;
  std::istringstream in(ReadFileToString(path));
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("exit_code: ", 0) == 0) {
      e.exit_code = std::atoi(line.c_str() + 11);
      have_code = true;
    } else if (line.rfind("stage: ", 0) == 0) {
      e.stage = line.substr(7);
    } else if (line.rfind("error: ", 0) == 0) {
      e.message = line.substr(7);
    }
  }
  if (!have_code) return std::nullopt;
  return e;
}

}  // namespace recon
