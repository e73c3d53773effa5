#pragma once
// Files of records read once, front to back, compressed: the external sorts' runs.
//
// A file is a sequence of frames, each [raw bytes: u32][packed bytes: u32][packed data]:
// up to 64 KiB of records packed by Blosc (LZ4 after a byte shuffle by record size, which
// puts the records' same bytes side by side, where sorted keys and nearby indices
// repeat). On the ingest's runs it takes the disk to 0.3 (corners by vertex) to 0.8
// (stars of a shuffled scan) of their size (docs/performance.md). Lossless: what is read
// is what was written, so the sorts' results do not change.
//
// Reading is consuming (a sort run is read once): the blocks read are given back to the
// file system as the reader goes (give_back, temp_dir.h).

#include <oneapi/tbb/parallel_for.h>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <type_traits>
#include <unistd.h>
#include <vector>

#include "metro/core/error.h"
#include "metro/core/temp_dir.h"

namespace metro {

namespace packing {
constexpr std::size_t kHeader = 8;
// Records a frame holds: 64 KiB of them, at least one.
constexpr std::size_t frame_records(std::size_t record_bytes) {
  return std::max<std::size_t>(1, (std::size_t(64) << 10) / record_bytes);
}
// The records a frame of R holds: the writer's frames, and the most a reader accepts.
template <class R>
constexpr std::size_t kFrame = frame_records(sizeof(R));
// The largest packed form of `raw_bytes`, header included.
std::size_t max_frame(std::size_t raw_bytes);
// Appends the frame of raw[0, n records of `record_bytes`) to `out`.
void pack(const void* raw, std::size_t n, std::size_t record_bytes, std::vector<char>& out);
// Unpacks `packed` bytes into raw_bytes at raw; a frame that does not unpack to exactly
// that is an IoError naming `path`.
void unpack(const char* packed, std::size_t packed_bytes, void* raw, std::size_t raw_bytes, const std::string& path);
}  // namespace packing

template <class R>
class PackedWriter {
  static_assert(std::is_trivially_copyable_v<R>);

public:
  // Writes through a buffer of about `buffer_bytes` of packed frames.
  PackedWriter(const std::string& path, std::size_t buffer_bytes) : path_(path) {
    fd_ = open_for_write(path, true);
    frame_.reserve(kFrame);
    limit_ = std::max(buffer_bytes, packing::max_frame(kFrame * sizeof(R)));
    out_.reserve(limit_ + packing::max_frame(kFrame * sizeof(R)));  // (never grown past)
  }
  ~PackedWriter() {
    if (fd_ >= 0) ::close(fd_);  // an abandoned writer: no flush
  }
  PackedWriter(const PackedWriter&) = delete;
  PackedWriter& operator=(const PackedWriter&) = delete;

  void push(const R& r) {
    frame_.push_back(r);
    if (frame_.size() == kFrame) pack_frame();
  }
  void close() {
    pack_frame();
    flush();
    const int fd = fd_;
    fd_ = -1;
    close_fd(fd, path_);
    std::vector<R>().swap(frame_);
    std::vector<char>().swap(out_);
  }

  // A whole sorted buffer as one file, its frames packed on all threads.
  static void write_all_records(const std::string& path, const std::vector<R>& v) {
    write_all_records(path, v.data(), v.size());
  }
  static void write_all_records(const std::string& path, const R* data, std::size_t size) {
    const std::size_t per = kFrame, frames = (size + per - 1) / per;
    const std::size_t batch = 16;  // frames packed at once (1 MiB of records: the memory beyond the buffer)
    std::vector<std::vector<char>> out(std::min(frames, batch));
    int fd = open_for_write(path, true);
    try {
      for (std::size_t b0 = 0; b0 < frames; b0 += batch) {
        const std::size_t nb = std::min(batch, frames - b0);
        tbb::parallel_for(std::size_t(0), nb, [&](std::size_t i) {
          const std::size_t first = (b0 + i) * per, n = std::min(per, size - first);
          out[i].clear();
          packing::pack(data + first, n, sizeof(R), out[i]);
        });
        for (std::size_t i = 0; i < nb; ++i) write_all(fd, out[i].data(), out[i].size(), path);
      }
    } catch (...) {
      ::close(fd);
      throw;
    }
    close_fd(fd, path);
  }

private:
  static constexpr std::size_t kFrame = packing::kFrame<R>;

  void pack_frame() {
    if (frame_.empty()) return;
    packing::pack(frame_.data(), frame_.size(), sizeof(R), out_);
    frame_.clear();
    if (out_.size() >= limit_) flush();
  }
  void flush() {
    if (!out_.empty()) write_all(fd_, out_.data(), out_.size(), path_);
    out_.clear();
  }

  std::string path_;
  int fd_ = -1;
  std::vector<R> frame_;
  std::vector<char> out_;
  std::size_t limit_ = 0;
};

template <class R>
class PackedReader {
  static_assert(std::is_trivially_copyable_v<R>);

public:
  PackedReader() = default;
  // Reads `path` once with about `buffer_bytes` of buffers, giving its blocks back.
  PackedReader(const std::string& path, std::size_t buffer_bytes) : path_(path) {
    fd_ = open_for_consuming(path);
    size_ = file_size(path);
    const std::size_t frame = packing::max_frame(packing::kFrame<R> * sizeof(R));
    buf_.resize(std::max(buffer_bytes > frame ? buffer_bytes - frame : 0, 2 * frame));
    frame_.reserve(packing::kFrame<R>);
  }
  PackedReader(PackedReader&& o) noexcept { swap(o); }
  PackedReader& operator=(PackedReader&& o) noexcept {
    swap(o);
    return *this;
  }
  ~PackedReader() {
    if (fd_ >= 0) ::close(fd_);
  }

  bool next(R& r) {
    if (pos_ == frame_.size() && !load()) return false;
    r = frame_[pos_++];
    // The next record's lines loaded ahead: a merge of many runs comes back to this one
    // only after the others' records, by when its frame has left the caches.
    const char* ahead = reinterpret_cast<const char*>(frame_.data() + pos_);
    __builtin_prefetch(ahead);
    __builtin_prefetch(ahead + sizeof(R) - 1);
    return true;
  }

private:
  void swap(PackedReader& o) noexcept {
    std::swap(path_, o.path_);
    std::swap(fd_, o.fd_);
    std::swap(size_, o.size_);
    std::swap(read_, o.read_);
    std::swap(used_, o.used_);
    std::swap(freed_, o.freed_);
    std::swap(buf_, o.buf_);
    std::swap(start_, o.start_);
    std::swap(end_, o.end_);
    std::swap(frame_, o.frame_);
    std::swap(pos_, o.pos_);
  }

  // At least `need` bytes in buf_[start_, end_), unless the file ends first.
  bool fill(std::size_t need) {
    if (end_ - start_ >= need) return true;
    std::memmove(buf_.data(), buf_.data() + start_, end_ - start_);
    end_ -= start_;
    start_ = 0;
    const std::size_t n = static_cast<std::size_t>(std::min<std::uint64_t>(buf_.size() - end_, size_ - read_));
    if (n > 0) pread_all(fd_, buf_.data() + end_, n, read_, path_);
    read_ += n;
    end_ += n;
    return end_ >= need;
  }

  bool load() {
    if (!fill(packing::kHeader)) {
      if (end_ == start_) return false;
      throw IoError(path_ + ": a packed run ends inside a frame's header");
    }
    std::uint32_t raw = 0, packed = 0;
    std::memcpy(&raw, buf_.data() + start_, 4);
    std::memcpy(&packed, buf_.data() + start_ + 4, 4);
    if (raw == 0 || raw % sizeof(R) != 0 || raw > packing::kFrame<R> * sizeof(R) ||
        packing::kHeader + packed > packing::max_frame(raw))
      throw IoError(path_ + ": a packed run's frame header is corrupt at byte " + std::to_string(used_));
    if (!fill(packing::kHeader + packed)) throw IoError(path_ + ": a packed run ends inside a frame");
    frame_.resize(raw / sizeof(R));
    packing::unpack(buf_.data() + start_ + packing::kHeader, packed, frame_.data(), raw, path_);
    start_ += packing::kHeader + packed;
    used_ += packing::kHeader + packed;
    freed_ = give_back(fd_, path_, freed_, used_);
    pos_ = 0;
    return true;
  }

  std::string path_;
  int fd_ = -1;
  std::uint64_t size_ = 0, read_ = 0;  // the file's bytes, and those read into buf_
  std::uint64_t used_ = 0;             // those unpacked
  std::uint64_t freed_ = 0;            // those given back
  std::vector<char> buf_;
  std::size_t start_ = 0, end_ = 0;
  std::vector<R> frame_;
  std::size_t pos_ = 0;
};

}  // namespace metro
