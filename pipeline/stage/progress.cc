#include "pipeline/stage/progress.h"

#include <algorithm>
#include <cstdio>

namespace recon {

double SecondsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}
void LogHeading(const std::string& text) { std::fprintf(stderr, "==== %s ====\n", text.c_str()); }
void LogInfo(const std::string& text) { std::fprintf(stderr, "%s\n", text.c_str()); }

Progress::Progress(std::string label, int64_t total, std::string unit, bool quiet)
    : label_(std::move(label)),
      unit_(std::move(unit)),
      total_(total),
      quiet_(quiet),
      start_(std::chrono::steady_clock::now()),
      last_(start_) {}

void Progress::Tick(int64_t n) {
  std::lock_guard<std::mutex> lock(mu_);
  done_ += n;
  const auto now = std::chrono::steady_clock::now();
  if (quiet_ || std::chrono::duration<double>(now - last_).count() < 1.0) return;
  last_ = now;
  const double el = std::chrono::duration<double>(now - start_).count();
  const double rate = done_ / std::max(el, 1e-9);
  std::fprintf(stderr, "[%s] %lld/%lld %s  %.1f/s  ETA %.1f s\n", label_.c_str(), (long long)done_, (long long)total_,
               unit_.c_str(), rate, rate > 0 ? (total_ - done_) / rate : 0.0);
}

void Progress::Done() {
  std::lock_guard<std::mutex> lock(mu_);
  if (quiet_) return;
  const double el = SecondsSince(start_);
  std::fprintf(stderr, "[%s] %lld %s in %.2f s (%.1f/s)\n", label_.c_str(), (long long)done_, unit_.c_str(), el,
               done_ / std::max(el, 1e-9));
}

}  // namespace recon
