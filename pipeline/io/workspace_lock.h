// One run per session folder at a time: an exclusive flock(2) on <session>/.recon.lock, held while
// the run works there. The kernel drops the lock when the process ends however it ends (kill -9
// included), so a stale lock file never blocks; the file holds the holder's pid while it runs
// (for the message of the run that finds it taken, and for `recon status`) and is emptied on
// release.
#pragma once

#include <optional>
#include <string>

namespace recon {

constexpr const char* kWorkspaceLockName = ".recon.lock";

class WorkspaceLock {
 public:
  // Creates the folder when needed. wait: block until the other run is done; otherwise throw
  // OutputError naming the lock file and the other process's pid at once.
  WorkspaceLock(const std::string& session_dir, bool wait);
  ~WorkspaceLock();
  WorkspaceLock(const WorkspaceLock&) = delete;
  WorkspaceLock& operator=(const WorkspaceLock&) = delete;

  // The pid of the process holding the lock of that folder, nullopt when none does (or the folder
  // has no lock file) or the holder has not written its pid yet (so never 0). Does not take the lock
  // (a probe that would take it releases it at once).
  static std::optional<long> Holder(const std::string& session_dir);

 private:
  int fd_ = -1;
};

}  // namespace recon
