// Progress and log lines of a stage on stderr (stdout carries the result lines).
#pragma once

#include <chrono>
#include <cstdint>
#include <mutex>
#include <string>

namespace recon {

// Throttled progress line ("[stage] 120/184 frames  45.1/s  ETA 1.8 s"), at most one a second;
// thread safe (Tick from OpenMP threads).
class Progress {
 public:
  Progress(std::string label, int64_t total, std::string unit, bool quiet);
  void Tick(int64_t n = 1);
  void Done();

 private:
  std::string label_, unit_;
  int64_t total_, done_ = 0;
  bool quiet_;
  std::mutex mu_;
  std::chrono::steady_clock::time_point start_, last_;
};

double SecondsSince(std::chrono::steady_clock::time_point t0);
void LogHeading(const std::string& text);  // "==== text ====" on stderr
void LogInfo(const std::string& text);

}  // namespace recon
