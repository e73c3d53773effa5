#pragma once
// Files of fixed-size, trivially copyable records: the storage of every out-of-core
// structure (sort runs, vertex files, triangle stores). Sequential, buffered I/O; memory
// is the buffer only. Write failures throw IoError (exit 3).

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <string>
#include <type_traits>
#include <unistd.h>
#include <vector>

#include "metro/core/temp_dir.h"

namespace metro {

template <class R>
class RecordWriter {
  static_assert(std::is_trivially_copyable_v<R>);

public:
  RecordWriter() = default;
  RecordWriter(const std::string& path, std::size_t buffer_bytes) { open(path, buffer_bytes); }
  ~RecordWriter() {
    if (fd_ >= 0) ::close(fd_);  // an abandoned writer: no flush
  }
  RecordWriter(const RecordWriter&) = delete;
  RecordWriter& operator=(const RecordWriter&) = delete;

  void open(const std::string& path, std::size_t buffer_bytes) {
    path_ = path;
    fd_ = open_for_write(path, true);
    buf_.clear();
    buf_.reserve(std::max<std::size_t>(1, buffer_bytes / sizeof(R)));
    count_ = 0;
  }
  void push(const R& r) {
    buf_.push_back(r);
    ++count_;
    if (buf_.size() == buf_.capacity()) flush();
  }
  void push(const R* r, std::size_t n) {
    for (std::size_t i = 0; i < n; ++i) push(r[i]);
  }
  void flush() {
    if (!buf_.empty()) write_all(fd_, buf_.data(), buf_.size() * sizeof(R), path_);
    buf_.clear();
  }
  // Flushes and closes; the file then holds count() records.
  void close() {
    if (fd_ < 0) return;
    flush();
    int fd = fd_;
    fd_ = -1;
    close_fd(fd, path_);
    std::vector<R>().swap(buf_);
  }
  std::uint64_t count() const { return count_; }
  const std::string& path() const { return path_; }

private:
  std::string path_;
  int fd_ = -1;
  std::vector<R> buf_;
  std::uint64_t count_ = 0;
};

// Reads records [first, first + count) of a record file sequentially.
template <class R>
class RecordReader {
  static_assert(std::is_trivially_copyable_v<R>);

public:
  RecordReader() = default;
  RecordReader(const std::string& path, std::size_t buffer_bytes, std::uint64_t first = 0,
               std::uint64_t count = ~std::uint64_t(0)) {
    open(path, buffer_bytes, first, count);
  }
  // A file read once from its start (a sort run): each block read is given back to the
  // disk (give_back, temp_dir.h); the file must not be read again.
  static RecordReader consuming(const std::string& path, std::size_t buffer_bytes) {
    RecordReader r;
    r.open(path, buffer_bytes, 0, ~std::uint64_t(0), true);
    return r;
  }
  ~RecordReader() {
    if (fd_ >= 0) ::close(fd_);
  }
  RecordReader(const RecordReader&) = delete;
  RecordReader& operator=(const RecordReader&) = delete;
  RecordReader(RecordReader&& o) noexcept { *this = std::move(o); }
  RecordReader& operator=(RecordReader&& o) noexcept {
    std::swap(path_, o.path_);
    std::swap(fd_, o.fd_);
    std::swap(buf_, o.buf_);
    std::swap(pos_, o.pos_);
    std::swap(buf_len_, o.buf_len_);
    std::swap(next_, o.next_);
    std::swap(end_, o.end_);
    std::swap(consume_, o.consume_);
    std::swap(freed_, o.freed_);
    return *this;
  }

  void open(const std::string& path, std::size_t buffer_bytes, std::uint64_t first = 0,
            std::uint64_t count = ~std::uint64_t(0), bool consume = false) {
    path_ = path;
    fd_ = consume ? open_for_consuming(path) : open_for_read(path);
    consume_ = consume;
    freed_ = 0;
    std::uint64_t total = file_size(path) / sizeof(R);
    next_ = std::min(first, total);
    end_ = count == ~std::uint64_t(0) ? total : std::min(total, first + count);
    buf_.assign(std::max<std::size_t>(1, buffer_bytes / sizeof(R)), R{});
    pos_ = buf_len_ = 0;
  }

  bool next(R& r) {
    if (pos_ == buf_len_ && !refill()) return false;
    r = buf_[pos_++];
    return true;
  }
  // The next block of up to `max` records, or nullptr at the end.
  const R* next_block(std::size_t& n) {
    if (pos_ == buf_len_ && !refill()) {
      n = 0;
      return nullptr;
    }
    n = buf_len_ - pos_;
    const R* p = buf_.data() + pos_;
    pos_ = buf_len_;
    return p;
  }
  std::uint64_t remaining() const { return (end_ - next_) + (buf_len_ - pos_); }

private:
  bool refill() {
    if (next_ >= end_) return false;
    std::size_t n = static_cast<std::size_t>(std::min<std::uint64_t>(buf_.size(), end_ - next_));
    pread_all(fd_, buf_.data(), n * sizeof(R), next_ * sizeof(R), path_);
    next_ += n;
    pos_ = 0;
    buf_len_ = n;
    if (consume_) freed_ = give_back(fd_, path_, freed_, next_ * sizeof(R));  // (now in the buffer)
    return true;
  }

  std::string path_;
  int fd_ = -1;
  std::vector<R> buf_;
  std::size_t pos_ = 0, buf_len_ = 0;
  std::uint64_t next_ = 0, end_ = 0;
  bool consume_ = false;
  std::uint64_t freed_ = 0;  // bytes given back from the file's start
};

// Random access to a record file: read(first, n, out).
template <class R>
class RecordFile {
  static_assert(std::is_trivially_copyable_v<R>);

public:
  RecordFile() = default;
  explicit RecordFile(const std::string& path) { open(path); }
  ~RecordFile() {
    if (fd_ >= 0) ::close(fd_);
  }
  RecordFile(const RecordFile&) = delete;
  RecordFile& operator=(const RecordFile&) = delete;

  void open(const std::string& path) {
    path_ = path;
    fd_ = open_for_read(path);
    count_ = file_size(path) / sizeof(R);
  }
  std::uint64_t size() const { return count_; }
  void read(std::uint64_t first, std::size_t n, R* out) const {
    pread_all(fd_, out, n * sizeof(R), first * sizeof(R), path_);
  }
  const std::string& path() const { return path_; }

private:
  std::string path_;
  int fd_ = -1;
  std::uint64_t count_ = 0;
};

}  // namespace metro
