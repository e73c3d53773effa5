#pragma once
// ReadAhead: a MeshReader's chunks, the next one decoded on another thread (a TBB task)
// while the caller works on the current one. The chunks, their order and the errors are
// the reader's own: a decoding error is raised by the next() that would have returned
// its chunk, after the caller has finished with every chunk before it, as when reading
// in line. With one thread (tbb::global_control), the task runs inside next(): the
// reader's work, in line. Memory: one chunk more than the reader alone.

#include <oneapi/tbb/task_group.h>

#include <cstddef>
#include <cstdint>
#include <exception>

#include "metro/io/mesh_reader.h"

namespace metro {

class ReadAhead {
public:
  // `ahead` false: next() is the reader's next(), nothing decoded ahead.
  ReadAhead(MeshReader& reader, std::size_t max_items, bool ahead)
      : reader_(reader), max_items_(max_items), ahead_(ahead) {}
  ReadAhead(const ReadAhead&) = delete;
  ReadAhead& operator=(const ReadAhead&) = delete;
  ~ReadAhead() {
    if (pending_) tasks_.wait();  // (a decode running when the caller gave up; its error is dropped)
  }

  // The next chunk, as MeshReader::next gives it (false and empty at the end).
  bool next(MeshChunk& chunk) {
    if (!ahead_) {
      const bool more = reader_.next(chunk, max_items_);
      bytes_read_ = reader_.bytes_read();
      return more;
    }
    if (ended_) {
      chunk.clear();
      return false;
    }
    if (!pending_) start();
    tasks_.wait();
    pending_ = false;
    if (error_) {
      ended_ = true;
      std::rethrow_exception(error_);
    }
    if (!ahead_more_) {
      ended_ = true;
      chunk.clear();
      bytes_read_ = ahead_bytes_;
      return false;
    }
    std::swap(chunk, ahead_chunk_);
    bytes_read_ = ahead_bytes_;
    start();
    return true;
  }

  // The reader's bytes_read() as of the chunk next() last returned.
  std::uint64_t bytes_read() const { return bytes_read_; }

private:
  void start() {
    pending_ = true;
    tasks_.run([this] {
      try {
        ahead_more_ = reader_.next(ahead_chunk_, max_items_);
        ahead_bytes_ = reader_.bytes_read();
      } catch (...) {
        error_ = std::current_exception();
      }
    });
  }

  MeshReader& reader_;
  std::size_t max_items_;
  bool ahead_;
  tbb::task_group tasks_;
  bool pending_ = false, ended_ = false;
  MeshChunk ahead_chunk_;
  bool ahead_more_ = false;
  std::uint64_t ahead_bytes_ = 0, bytes_read_ = 0;
  std::exception_ptr error_;
};

}  // namespace metro
