#include "metro/core/temp_dir.h"

#include <dirent.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <algorithm>
#include <cstring>
#include <filesystem>
#include <mutex>
#include <unordered_map>
#include <vector>

#include "metro/core/error.h"

namespace metro {

namespace {

// The scratch meter (temp_dir.h): the live TempDirs' roots and their files' sizes.
struct ScratchMeter {
  std::mutex m;
  std::vector<std::string> roots;
  std::unordered_map<std::string, std::uint64_t> sizes;
  std::uint64_t total = 0, peak = 0;

  bool under_root(const std::string& path) const {
    for (const std::string& r : roots)
      if (path.size() > r.size() && path.compare(0, r.size(), r) == 0 && path[r.size()] == '/') return true;
    return false;
  }
  void set(const std::string& path, std::uint64_t size) {
    std::lock_guard<std::mutex> lock(m);
    if (!under_root(path)) return;
    std::uint64_t& s = sizes[path];
    total = total - s + size;
    s = size;
    peak = std::max(peak, total);
  }
  void forget(const std::string& path) {
    std::lock_guard<std::mutex> lock(m);
    auto it = sizes.find(path);
    if (it == sizes.end()) return;
    total -= it->second;
    sizes.erase(it);
  }
  void add_root(const std::string& r) {
    std::lock_guard<std::mutex> lock(m);
    roots.push_back(r);
  }
  void remove_root(const std::string& r) {
    std::lock_guard<std::mutex> lock(m);
    auto it = std::find(roots.begin(), roots.end(), r);
    if (it != roots.end()) roots.erase(it);
  }
};

ScratchMeter& meter() {
  static ScratchMeter* m = new ScratchMeter;  // (never destroyed: TempDirs may outlive statics)
  return *m;
}

void note_size(int fd, const std::string& path) {
  struct stat st {};
  if (::fstat(fd, &st) == 0) meter().set(path, static_cast<std::uint64_t>(st.st_size));
}

}  // namespace

std::uint64_t scratch_bytes() {
  std::lock_guard<std::mutex> lock(meter().m);
  return meter().total;
}

std::uint64_t scratch_peak_bytes() {
  std::lock_guard<std::mutex> lock(meter().m);
  return meter().peak;
}

void scratch_note(const std::string& path) {
  meter().set(path, file_size(path));
}

std::string absolute_path(const std::string& path) {
  if (path.empty() || path == "-") return path;
  std::error_code ec;
  const std::filesystem::path p = std::filesystem::absolute(path, ec);
  return ec ? path : p.lexically_normal().string();
}

std::string default_temp_parent() {
  const char* t = std::getenv("TMPDIR");
  if (t && *t) return t;
  return "/tmp";
}

TempDir::TempDir(const std::string& parent, const std::string& prefix) {
  std::string base = parent.empty() ? default_temp_parent() : parent;
  std::string tmpl = base + "/" + prefix + ".XXXXXX";
  std::vector<char> buf(tmpl.begin(), tmpl.end());
  buf.push_back('\0');
  if (!::mkdtemp(buf.data())) throw IoError(errno_message(base, errno) + " (cannot create a temporary directory)");
  path_ = buf.data();
  meter().add_root(path_);
}

TempDir::TempDir(const std::string& path) : path_(path), remove_(false) {
  if (::mkdir(path.c_str(), 0700) != 0 && errno != EEXIST)
    throw IoError(errno_message(path, errno) + " (cannot create the temporary directory)");
  meter().add_root(path_);
}

TempDir::~TempDir() {
  if (remove_) remove_tree(path_);
  meter().remove_root(path_);
}

std::string TempDir::unique(const std::string& stem) { return file(stem + "." + std::to_string(counter_++)); }

void remove_tree(const std::string& path) {
  struct stat st {};
  if (::lstat(path.c_str(), &st) != 0) return;
  if (S_ISDIR(st.st_mode)) {
    if (DIR* d = ::opendir(path.c_str())) {
      while (dirent* e = ::readdir(d)) {
        if (std::strcmp(e->d_name, ".") == 0 || std::strcmp(e->d_name, "..") == 0) continue;
        remove_tree(path + "/" + e->d_name);
      }
      ::closedir(d);
    }
    ::rmdir(path.c_str());
  } else {
    ::unlink(path.c_str());
    meter().forget(path);
  }
}

int open_for_write(const std::string& path, bool truncate) {
  int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC | (truncate ? O_TRUNC : 0), 0644);
  if (fd < 0) throw IoError(errno_message(path, errno));
  note_size(fd, path);
  return fd;
}

int open_for_read(const std::string& path) {
  int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw IoError(errno_message(path, errno));
  return fd;
}

int open_for_consuming(const std::string& path) {
  int fd = ::open(path.c_str(), O_RDWR | O_CLOEXEC);
  if (fd < 0) throw IoError(errno_message(path, errno));
  return fd;
}

std::uint64_t give_back(int fd, const std::string& path, std::uint64_t freed, std::uint64_t offset) {
  constexpr std::uint64_t kGrain = std::uint64_t(1) << 16;
  const std::uint64_t upto = offset / kGrain * kGrain;
  if (upto <= freed) return freed;
  if (::fallocate(fd, FALLOC_FL_PUNCH_HOLE | FALLOC_FL_KEEP_SIZE, static_cast<off_t>(freed),
                  static_cast<off_t>(upto - freed)) != 0)
    return freed;  // (EOPNOTSUPP and the like: the file keeps its blocks)
  const std::uint64_t size = file_size(path);
  meter().set(path, size > upto ? size - upto : 0);
  return upto;
}

void write_all(int fd, const void* data, std::size_t n, const std::string& path) {
  const char* p = static_cast<const char*>(data);
  while (n > 0) {
    ssize_t w = ::write(fd, p, n);
    if (w < 0) {
      if (errno == EINTR) continue;
      throw IoError(errno_message(path, errno));
    }
    p += w;
    n -= static_cast<std::size_t>(w);
  }
  note_size(fd, path);
}

void pwrite_all(int fd, const void* data, std::size_t n, std::uint64_t offset, const std::string& path) {
  const char* p = static_cast<const char*>(data);
  while (n > 0) {
    ssize_t w = ::pwrite(fd, p, n, static_cast<off_t>(offset));
    if (w < 0) {
      if (errno == EINTR) continue;
      throw IoError(errno_message(path, errno));
    }
    p += w;
    n -= static_cast<std::size_t>(w);
    offset += static_cast<std::uint64_t>(w);
  }
  note_size(fd, path);
}

void pread_all(int fd, void* data, std::size_t n, std::uint64_t offset, const std::string& path) {
  char* p = static_cast<char*>(data);
  while (n > 0) {
    ssize_t r = ::pread(fd, p, n, static_cast<off_t>(offset));
    if (r < 0) {
      if (errno == EINTR) continue;
      throw IoError(errno_message(path, errno));
    }
    if (r == 0) throw IoError(path + ": unexpected end of a temporary file (was it changed by another process?)");
    p += r;
    n -= static_cast<std::size_t>(r);
    offset += static_cast<std::uint64_t>(r);
  }
}

std::uint64_t file_size(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return 0;
  return static_cast<std::uint64_t>(st.st_size);
}

bool file_exists(const std::string& path) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0;
}

void rename_file(const std::string& from, const std::string& to) {
  if (::rename(from.c_str(), to.c_str()) != 0) throw IoError(errno_message(to, errno));
  meter().forget(from);
  scratch_note(to);
}

void close_fd(int fd, const std::string& path) {
  if (fd >= 0 && ::close(fd) != 0 && errno != EINTR) throw IoError(errno_message(path, errno));
}

void write_whole_file(const std::string& path, const std::string& data) {
  const std::string part = path + ".part";
  const int fd = open_for_write(part, true);
  try {
    write_all(fd, data.data(), data.size(), part);
  } catch (...) {
    close_fd(fd, part);
    remove_tree(part);
    throw;
  }
  close_fd(fd, part);
  rename_file(part, path);
}

}  // namespace metro
