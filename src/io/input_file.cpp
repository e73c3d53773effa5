#include "metro/io/input_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cstring>

namespace metro {

namespace {
inline bool is_blank(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v'; }
inline bool is_space(char c) { return is_blank(c) || c == '\n'; }
}  // namespace

int open_regular_file(const std::string& path, struct stat& st) {
  // O_NONBLOCK: a FIFO's open() returns at once instead of waiting for a writer.
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (fd < 0) throw parse_error(path, std::string("cannot open: ") + std::strerror(errno));
  if (::fstat(fd, &st) != 0) {
    const int err = errno;
    ::close(fd);
    throw parse_error(path, std::string("cannot stat: ") + std::strerror(err));
  }
  if (!S_ISREG(st.st_mode)) {
    ::close(fd);
    throw parse_error(path, S_ISDIR(st.st_mode) ? "is a directory, not a mesh file"
                                                : "is not a regular file (a FIFO, socket or device): metro reads mesh files");
  }
  ::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) & ~O_NONBLOCK);
  return fd;
}

InputFile::InputFile(std::string path, std::size_t buffer_bytes)
    : path_(std::move(path)), buf_(std::max<std::size_t>(buffer_bytes, 4096)) {
  struct stat st {};
  fd_ = open_regular_file(path_, st);
  size_ = static_cast<std::uint64_t>(st.st_size);
#ifdef POSIX_FADV_SEQUENTIAL
  ::posix_fadvise(fd_, 0, 0, POSIX_FADV_SEQUENTIAL);
#endif
  pos_ = end_ = buf_.data();
}

InputFile::~InputFile() {
  if (fd_ >= 0) ::close(fd_);
}

std::size_t InputFile::fill(std::size_t n) {
  std::size_t have = static_cast<std::size_t>(end_ - pos_);
  if (have >= n) return have;
  n = std::min(n, buf_.size());
  if (pos_ != buf_.data()) {
    std::memmove(buf_.data(), pos_, have);
    pos_ = buf_.data();
    end_ = pos_ + have;
  }
  while (have < n) {
    ssize_t got = ::read(fd_, end_, buf_.size() - have);
    if (got < 0) {
      if (errno == EINTR) continue;
      throw parse_error_at_byte(path_, offset(), std::string("read failed: ") + std::strerror(errno));
    }
    if (got == 0) break;
    end_ += got;
    have += static_cast<std::size_t>(got);
    file_pos_ += static_cast<std::uint64_t>(got);
  }
  return have;
}

bool InputFile::at_end() { return fill(1) == 0; }

const char* InputFile::take(std::size_t n, const char* what) {
  if (fill(n) < n) fail_at_byte(std::string("truncated: the file ends inside ") + what);
  const char* p = pos_;
  pos_ += n;
  return p;
}

const char* InputFile::try_take(std::size_t n) {
  if (fill(n) < n) return nullptr;
  const char* p = pos_;
  pos_ += n;
  return p;
}

void InputFile::read(void* dst, std::size_t n, const char* what) {
  char* out = static_cast<char*>(dst);
  while (n > 0) {
    std::size_t chunk = std::min(n, buf_.size());
    std::memcpy(out, take(chunk, what), chunk);
    out += chunk;
    n -= chunk;
  }
}

void InputFile::skip(std::uint64_t n, const char* what) {
  while (n > 0) {
    std::size_t chunk = static_cast<std::size_t>(std::min<std::uint64_t>(n, buf_.size()));
    take(chunk, what);
    n -= chunk;
  }
}

int InputFile::peek() {
  if (fill(1) == 0) return -1;
  return static_cast<unsigned char>(*pos_);
}

int InputFile::get() {
  if (fill(1) == 0) return -1;
  char c = *pos_++;
  if (c == '\n') ++line_;
  return static_cast<unsigned char>(c);
}

bool InputFile::skip_blanks(bool cross_lines) {
  for (;;) {
    if (pos_ == end_ && fill(1) == 0) return false;
    while (pos_ < end_) {
      char c = *pos_;
      if (is_blank(c)) {
        ++pos_;
      } else if (c == '\n') {
        if (!cross_lines) return false;
        ++pos_;
        ++line_;
      } else {
        return true;
      }
    }
  }
}

std::string_view InputFile::token(bool cross_lines) {
  if (!skip_blanks(cross_lines)) return {};
  std::size_t len = 0;
  for (;;) {
    std::size_t avail = static_cast<std::size_t>(end_ - pos_);
    while (len < avail) {
      if (is_space(pos_[len])) {
        std::string_view t(pos_, len);
        pos_ += len;
        return t;
      }
      ++len;
    }
    if (len >= buf_.size()) fail_at_line("a token longer than " + std::to_string(buf_.size()) + " bytes");
    if (fill(len + 1) <= len) break;  // the file ends with this token
  }
  std::string_view t(pos_, len);
  pos_ += len;
  return t;
}

bool InputFile::read_line(std::string& out) {
  out.clear();
  if (fill(1) == 0) return false;
  for (;;) {
    char* nl = static_cast<char*>(std::memchr(pos_, '\n', static_cast<std::size_t>(end_ - pos_)));
    if (nl) {
      out.append(pos_, nl);
      pos_ = nl + 1;
      ++line_;
      break;
    }
    out.append(pos_, end_);
    pos_ = end_;
    if (out.size() > (std::size_t(1) << 26)) fail_at_line("a line longer than 64 MiB");
    if (fill(1) == 0) break;
  }
  if (!out.empty() && out.back() == '\r') out.pop_back();
  return true;
}

void InputFile::skip_utf8_bom() {
  if (offset() != 0 || fill(3) < 3) return;
  if (static_cast<unsigned char>(pos_[0]) == 0xEF && static_cast<unsigned char>(pos_[1]) == 0xBB &&
      static_cast<unsigned char>(pos_[2]) == 0xBF)
    pos_ += 3;
}

void InputFile::skip_line() {
  for (;;) {
    if (pos_ == end_ && fill(1) == 0) return;
    char* nl = static_cast<char*>(std::memchr(pos_, '\n', static_cast<std::size_t>(end_ - pos_)));
    if (nl) {
      pos_ = nl + 1;
      ++line_;
      return;
    }
    pos_ = end_;
  }
}

void InputFile::fail_at_line(const std::string& what) const { throw parse_error_at_line(path_, line_, what); }
void InputFile::fail_at_byte(const std::string& what) const { throw parse_error_at_byte(path_, offset(), what); }
void InputFile::fail_at_byte(std::uint64_t byte, const std::string& what) const {
  throw parse_error_at_byte(path_, byte, what);
}

}  // namespace metro
