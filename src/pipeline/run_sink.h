#pragma once
// RunSink: a side's chunks into a run file, committed by a writer thread of its own.

#include <condition_variable>
#include <deque>
#include <exception>
#include <mutex>
#include <thread>

#include "metro/compare/chunk_sink.h"
#include "metro/run/run_file.h"

namespace metro {

// Chunks go to the run file from a writer thread, so that HDF5's compression and I/O
// overlap the next chunk's queries. One chunk in flight at most (the memory plan counts
// two chunks of samples: one computed, one written).
class RunSink final : public ChunkSink {
public:
  explicit RunSink(RunFile& run) : run_(run), thread_([this] { loop(); }) {}
  ~RunSink() override {
    {
      std::lock_guard<std::mutex> l(m_);
      stop_ = true;
    }
    cv_.notify_all();
    thread_.join();
  }
  std::uint64_t committed(Side side) const override { return run_.committed(side); }
  SideAccumulator committed_accumulator(Side side) const override { return run_.committed_accumulator(side); }
  BoundStats committed_bounds(Side side) const override { return run_.committed_bounds(side); }
  std::optional<VertexMaxima> stored_vertices(Side side) const override { return run_.stored_vertices(side); }
  void store_vertices(Side side, const VertexMaxima& v) override {
    flush();
    run_.store_vertices(side, v);
  }
  std::vector<ChunkRange> plan(Side side, std::vector<ChunkRange> proposed) override {
    flush();
    return run_.plan(side, std::move(proposed));
  }
  void write(ChunkSamples&& c) override {
    std::unique_lock<std::mutex> l(m_);
    cv_.wait(l, [&] { return queue_.empty() || error_; });
    rethrow();
    queue_.push_back(std::move(c));
    cv_.notify_all();
  }
  void flush() override {
    std::unique_lock<std::mutex> l(m_);
    cv_.wait(l, [&] { return (queue_.empty() && !busy_) || error_; });
    rethrow();
  }

private:
  void rethrow() {
    if (error_) std::rethrow_exception(error_);
  }
  void loop() {
    std::unique_lock<std::mutex> l(m_);
    for (;;) {
      cv_.wait(l, [&] { return stop_ || !queue_.empty(); });
      if (queue_.empty()) return;
      ChunkSamples c = std::move(queue_.front());
      queue_.pop_front();
      busy_ = true;
      l.unlock();
      std::exception_ptr e;
      try {
        if (!error_) run_.commit(std::move(c));
      } catch (...) {
        e = std::current_exception();
      }
      l.lock();
      busy_ = false;
      if (e && !error_) error_ = e;
      cv_.notify_all();
    }
  }

  RunFile& run_;
  std::mutex m_;
  std::condition_variable cv_;
  std::deque<ChunkSamples> queue_;
  bool busy_ = false, stop_ = false;
  std::exception_ptr error_;
  std::thread thread_;
};

}  // namespace metro
