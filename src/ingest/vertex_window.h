#pragma once
// The ingest's local dereference (ingest.cpp). Private to the ingest stage.
//
// Scanners, VRIP, Poisson and every "streaming mesh" (Isenburg & Lindstrom 2005) write
// faces whose corners refer to vertices near one another in the file: a front that moves
// through the vertex list as the faces go. A corner whose vertex lies in a window of the
// `window` vertices below the front (the largest index referred to so far, plus one) gets
// its coordinates from the window, in face order, with no sort; the others (behind the
// window) go through the external sort by vertex and the merge with the vertex file, as
// every corner did before. The rule depends on the sequence of indices only, so a second
// window over the same faces (the faces' pass) finds the same corners in it, in the same
// order, and takes the others from the sort.
//
// A mesh whose vertices all fit the window is dereferenced without a sort whatever its
// order; a shuffled one (metro_gen --shuffle) finds about window / vertices of its
// corners in it.

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <memory>
#include <new>
#include <string>
#include <vector>

#include "metro/core/error.h"
#include "metro/core/temp_dir.h"
#include "metro/core/vec.h"
#include "metro/ingest/record_file.h"

namespace metro::detail {

class VertexWindow {
public:
  // Over the vertex file `path` (Vec3 records), of which the first `available` are
  // written (set_available: more, as a reader produces them). A consuming window is the
  // file's last reader: it gives back the blocks behind it (give_back, temp_dir.h).
  VertexWindow(const std::string& path, std::size_t window, bool consuming = false)
      : path_(path), window_(window), consuming_(consuming) {
    std::size_t c = 1;
    while (c < window_ + kBlock) c <<= 1;
    mask_ = c - 1;
    // malloc: pages the window never reaches stay unmapped.
    ring_.reset(static_cast<Vec3*>(std::malloc(c * sizeof(Vec3))));
    if (!ring_) throw std::bad_alloc();
    fd_ = consuming_ ? open_for_consuming(path_) : open_for_read(path_);
  }
  ~VertexWindow() {
    if (fd_ >= 0) ::close(fd_);
  }
  VertexWindow(const VertexWindow&) = delete;
  VertexWindow& operator=(const VertexWindow&) = delete;

  void set_available(std::uint64_t n) { available_ = n; }
  std::uint64_t front() const { return front_; }  // the largest index found so far, plus one

  // Whether vertex v is in the window after the front has moved past it; if so, its
  // coordinates. v < available.
  bool find(std::uint32_t v, Vec3& p) {
    if (v >= front_) {
      front_ = std::uint64_t(v) + 1;
      if (front_ > read_) advance();
    }
    if (std::uint64_t(v) + window_ < front_) return false;
    p = ring_[v & mask_];
    return true;
  }

  // Every vertex [0, n) in the ring, n <= available, if they fit it without wrapping (what
  // has not been read yet is read now): then data()[v] is vertex v. False if they do not.
  bool hold_all(std::uint64_t n) {
    if (n > mask_ + 1 || n > available_ || read_ > n) return false;
    if (read_ < n) pread_all(fd_, ring_.get() + read_, (n - read_) * sizeof(Vec3), read_ * sizeof(Vec3), path_);
    read_ = n;
    return true;
  }
  const Vec3* data() const { return ring_.get(); }

  static constexpr std::size_t kBlock = std::size_t(1) << 12;  // vertices read ahead at once

private:
  struct Free {
    void operator()(Vec3* p) const { std::free(p); }
  };

  // Reads up to a block past the front, keeping the window below it.
  void advance() {
    if (front_ > available_) throw InternalError(path_ + ": a corner refers to a vertex not yet read");
    const std::uint64_t cap = mask_ + 1;
    std::uint64_t to = std::min<std::uint64_t>(available_, std::max<std::uint64_t>(front_, read_ + kBlock));
    std::uint64_t from = to - read_ > cap ? to - cap : read_;
    while (from < to) {
      const std::uint64_t slot = from & mask_, n = std::min(to - from, cap - slot);
      pread_all(fd_, ring_.get() + slot, n * sizeof(Vec3), from * sizeof(Vec3), path_);
      from += n;
    }
    read_ = to;
    if (consuming_ && front_ > window_) freed_ = give_back(fd_, path_, freed_, (front_ - window_) * sizeof(Vec3));
  }

  std::string path_;
  std::uint64_t window_;
  bool consuming_;
  std::uint64_t freed_ = 0;  // bytes given back from the file's start
  std::uint64_t mask_ = 0;
  std::unique_ptr<Vec3[], Free> ring_;
  int fd_ = -1;
  std::uint64_t available_ = 0;
  std::uint64_t front_ = 0;  // the largest index found so far, plus one
  std::uint64_t read_ = 0;   // vertices [read_ - capacity, read_) are in the ring
};

// Vertices [lo, hi) of the vertex file in memory, a range slid forward: the sorted stars'
// positions for their feature edges' lengths, and the higher ends of those the stars'
// range lacked, asked for in ascending order (ingest.cpp). A slide reads only the
// vertices it adds.
class VertexRange {
public:
  explicit VertexRange(const std::string& path) : file_(path) {}
  // Holds [lo, min(hi, the file's vertices)) after, lo among them; lo and hi never go back.
  void slide(std::uint64_t lo, std::uint64_t hi) {
    hi = std::min(hi, file_.size());
    if (lo < lo_ || hi < hi_ || lo >= hi)
      throw InternalError(file_.path() + ": a vertex range slid back or past its end");
    const std::uint64_t keep = lo < hi_ ? hi_ - lo : 0;
    if (keep > 0) std::copy(buf_.end() - static_cast<std::ptrdiff_t>(keep), buf_.end(), buf_.begin());
    buf_.resize(static_cast<std::size_t>(hi - lo));
    if (hi - lo > keep) file_.read(lo + keep, static_cast<std::size_t>(hi - lo - keep), buf_.data() + keep);
    lo_ = lo;
    hi_ = hi;
  }
  std::uint64_t lo() const { return lo_; }
  std::uint64_t hi() const { return hi_; }
  const Vec3* data() const { return buf_.data(); }

private:
  RecordFile<Vec3> file_;
  std::vector<Vec3> buf_;
  std::uint64_t lo_ = 0, hi_ = 0;
};

// Records pushed in order and read back once in that order: in memory up to
// `memory_bytes`, then in a file of the TempDir.
template <class R>
class Spool {
public:
  Spool(std::size_t memory_bytes, TempDir& tmp, std::string name)
      : cap_(std::max<std::size_t>(1, memory_bytes / sizeof(R))), tmp_(tmp), name_(std::move(name)) {}
  ~Spool() {
    reader_.reset();
    if (!path_.empty()) remove_tree(path_);
  }
  Spool(const Spool&) = delete;
  Spool& operator=(const Spool&) = delete;

  void reserve(std::uint64_t n) { mem_.reserve(static_cast<std::size_t>(std::min<std::uint64_t>(n, cap_))); }
  void push(const R& r) {
    if (writer_) {
      writer_->push(r);
      return;
    }
    if (mem_.size() < cap_) {
      mem_.push_back(r);
      return;
    }
    path_ = tmp_.unique(name_);
    writer_ = std::make_unique<RecordWriter<R>>(path_, std::size_t(1) << 20);
    for (const R& m : mem_) writer_->push(m);
    std::vector<R>().swap(mem_);
    writer_->push(r);
  }
  // Ends the input (the first time); next() then reads it back from the start, again at
  // each call: `consuming` for the last read, which gives the file's blocks back.
  void finish(bool consuming = true) {
    pos_ = 0;
    if (writer_) {
      writer_->close();
      writer_.reset();
    }
    if (path_.empty()) return;
    reader_.reset();
    reader_ = consuming ? std::make_unique<RecordReader<R>>(RecordReader<R>::consuming(path_, std::size_t(1) << 20))
                        : std::make_unique<RecordReader<R>>(path_, std::size_t(1) << 20);
  }
  // Whether every record is in memory (no file), and then they are memory()[0, pushed).
  bool in_memory() const { return path_.empty(); }
  const R* memory() const { return mem_.data(); }
  bool next(R& out) {
    if (reader_) return reader_->next(out);
    if (pos_ == mem_.size()) return false;
    out = mem_[pos_++];
    return true;
  }

private:
  std::size_t cap_;
  TempDir& tmp_;
  std::string name_;
  std::vector<R> mem_;
  std::size_t pos_ = 0;
  std::string path_;
  std::unique_ptr<RecordWriter<R>> writer_;
  std::unique_ptr<RecordReader<R>> reader_;
};

}  // namespace metro::detail
