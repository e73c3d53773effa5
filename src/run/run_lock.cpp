// One writer a run file (run_file.h: RunLock).

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <string>

#include "metro/core/error.h"
#include "metro/run/run_file.h"

namespace metro {

RunLock::RunLock(const std::string& lock_path, const std::string& run_path) : path_(lock_path) {
  fd_ = ::open(lock_path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0) throw IoError(run_path + ": cannot create its lock " + lock_path + ": " + std::strerror(errno));
  struct flock fl {};
  fl.l_type = F_WRLCK;
  fl.l_whence = SEEK_SET;
  if (::fcntl(fd_, F_SETLK, &fl) == 0) return;
  const int err = errno;
  struct flock who {};
  who.l_type = F_WRLCK;
  who.l_whence = SEEK_SET;
  const bool known = ::fcntl(fd_, F_GETLK, &who) == 0 && who.l_type != F_UNLCK;
  ::close(fd_);
  fd_ = -1;
  if (err == EACCES || err == EAGAIN)
    throw IoError(run_path + ": another metro is writing this run file" +
                  (known ? " (pid " + std::to_string(who.l_pid) + ")" : std::string()) +
                  "; wait for it, or give another -o");
  throw IoError(run_path + ": cannot lock " + lock_path + ": " + std::strerror(err));
}

RunLock::~RunLock() {
  if (fd_ >= 0) ::close(fd_);  // releases the lock
}

}  // namespace metro
