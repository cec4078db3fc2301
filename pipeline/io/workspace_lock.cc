#include "pipeline/io/workspace_lock.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "pipeline/core/error.h"
#include "pipeline/io/file_util.h"

namespace recon {
namespace {

long ReadPid(int fd) {
  char buf[32] = {0};
  const ssize_t n = ::pread(fd, buf, sizeof(buf) - 1, 0);
  return n > 0 ? std::strtol(buf, nullptr, 10) : 0;
}

}  // namespace

WorkspaceLock::WorkspaceLock(const std::string& session_dir, bool wait) {
  MakeDirs(session_dir);
  const std::string path = JoinPath(session_dir, kWorkspaceLockName);
  fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0) throw OutputError(path, std::string("cannot open the workspace lock: ") + std::strerror(errno));
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    const int e = errno;
    if (e != EWOULDBLOCK) {
      ::close(fd_);
      throw OutputError(path, std::string("cannot lock the workspace: ") + std::strerror(e));
    }
    const long pid = ReadPid(fd_);
    if (!wait) {
      ::close(fd_);
      throw OutputError(path, "another recon run" + (pid > 0 ? " (pid " + std::to_string(pid) + ")" : std::string()) +
                                  " is working on this session; wait for it to finish, or pass --wait-lock");
    }
    int rc;
    while ((rc = ::flock(fd_, LOCK_EX)) != 0 && errno == EINTR) {
    }
    if (rc != 0) {
      const int e2 = errno;
      ::close(fd_);
      throw OutputError(path, std::string("cannot lock the workspace: ") + std::strerror(e2));
    }
  }
  const std::string pid = std::to_string(::getpid()) + "\n";
  if (::ftruncate(fd_, 0) != 0 || ::pwrite(fd_, pid.data(), pid.size(), 0) != static_cast<ssize_t>(pid.size())) {
    // The lock holds without the pid; only the other run's message loses it.
  }
}

WorkspaceLock::~WorkspaceLock() {
  if (fd_ < 0) return;
  if (::ftruncate(fd_, 0) != 0) {
  }  // an emptied file: no pid left behind for a run that is over
  ::flock(fd_, LOCK_UN);
  ::close(fd_);
}

std::optional<long> WorkspaceLock::Holder(const std::string& session_dir) {
  const std::string path = JoinPath(session_dir, kWorkspaceLockName);
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return std::nullopt;
  std::optional<long> holder;
  if (::flock(fd, LOCK_SH | LOCK_NB) != 0) {
    // Held, but the holder may not have written its pid yet: unknown until it has (never 0, which
    // a caller passing it to kill() would turn into its own process group).
    if (errno == EWOULDBLOCK) {
      const long pid = ReadPid(fd);
      if (pid > 0) holder = pid;
    }
  } else {
    ::flock(fd, LOCK_UN);
  }
  ::close(fd);
  return holder;
}

}  // namespace recon
