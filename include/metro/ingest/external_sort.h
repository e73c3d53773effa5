#pragma once
// ExternalSorter: sorts any number of fixed-size records in bounded memory.
//
// Records are pushed into a buffer of `memory_bytes`; a full buffer is sorted and written
// to a run file in the TempDir; finish() merges the runs (several passes if there are more
// runs than the budget can hold read buffers for). A sorter whose input fits its buffer
// never touches the disk: the same code serves small meshes in memory and huge ones out
// of core, which is what keeps results identical for every --memory-limit.
//
// `Less` must be a strict total order on the records that matter (ties are broken by
// nothing in particular), so that the output is the same whatever the budget, unless
// what reads the output does not depend on the order of ties (the ingest's stars, by
// vertex alone).
//
// Cost: O(n log n) comparisons, a buffer's sort on all threads (tbb::parallel_sort, in
// place: no memory beyond the buffer; ties are ordered by nothing in particular either
// way), or, for records with a radix key ordered by their operator< (radix_sort.h), a
// radix sort in place; I/O of 2 n sizeof(R) bytes per merge pass, less what the packing saves: the runs
// are packed (packed_file.h), read once, and a merge gives back each block it has read:
// the disk holds about the records not yet merged, packed, not all of them until the
// merge ends.

#include <oneapi/tbb/global_control.h>
#include <oneapi/tbb/parallel_sort.h>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <type_traits>
#include <utility>
#include <vector>

#include "metro/ingest/packed_file.h"
#include "metro/ingest/radix_sort.h"
#include "metro/core/temp_dir.h"

namespace metro {

template <class R, class Less = std::less<R>>
class ExternalSorter {
public:
  static constexpr std::size_t kMinReadBuffer = std::size_t(256) << 10;

  ExternalSorter(std::size_t memory_bytes, TempDir& tmp, std::string name, Less less = Less())
      : memory_(std::max<std::size_t>(memory_bytes, 4 * kMinReadBuffer)), tmp_(tmp), name_(std::move(name)),
        less_(less),
        heads_(less) {
    buffer_.reserve(std::max<std::size_t>(16, memory_ / sizeof(R)));
  }
  ExternalSorter(const ExternalSorter&) = delete;
  ExternalSorter& operator=(const ExternalSorter&) = delete;
  ~ExternalSorter() {
    if (background_.joinable()) {
      background_.join();
      runs_.push_back(pending_);
    }
    readers_.clear();
    for (const auto& r : runs_) remove_tree(r);
  }

  void push(const R& r) {
    ++size_;
    if (half_) {
      buffer_[cur_ * half_ + fill_++] = r;
      if (fill_ == half_) spill_half();
      return;
    }
    buffer_.push_back(r);
    if (buffer_.size() == buffer_.capacity()) {
      spill();
      start_halves();
    }
  }
  std::uint64_t size() const { return size_; }
  bool spilled() const { return !runs_.empty(); }
  // Whether the next push spills the buffer for the first time (it fills it).
  bool full_before_spill() const { return runs_.empty() && !half_ && buffer_.size() + 1 >= buffer_.capacity(); }
  // Lets the sorter spill by halves on a thread of its own once it has spilled whole (see
  // start_halves); off by default. The ingest's sorts use it.
  void spill_by_halves(bool on) { by_halves_ = on; }

  // Ends the input. Afterwards next() yields the records in order. A sorter that spilled
  // frees its buffer here and opens its merge lazily, on the first next(), with read
  // buffers of `merge_bytes` in all (0: the construction budget), so that finished
  // sorters waiting their turn hold no memory.
  void finish(std::size_t merge_bytes = 0) {
    if (finished_) return;
    finished_ = true;
    merge_memory_ = merge_bytes ? std::max(merge_bytes, 2 * kMinReadBuffer) : memory_;
    if (runs_.empty()) {
      sort_buffer();
      return;
    }
    if (half_) {
      join_background();
      if (fill_) write_run(buffer_.data() + cur_ * half_, fill_, tmp_.unique(name_ + ".run"));
      half_ = fill_ = 0;
    } else if (!buffer_.empty()) {
      spill();
    }
    std::vector<R>().swap(buffer_);
  }

  bool next(R& out) {
    if (runs_.empty()) {
      if (pos_ == buffer_.size()) return false;
      out = buffer_[pos_++];
      return true;
    }
    if (!merging_) open_merge();
    if (heads_.empty()) return false;
    out = heads_.top();
    heads_.advance(readers_);
    return true;
  }

  // The sorted records, when the input never spilled (after finish()); moves them out.
  bool take_in_memory(std::vector<R>& out) {
    if (!finished_ || !runs_.empty()) return false;
    out = std::move(buffer_);
    buffer_.clear();
    pos_ = 0;
    return true;
  }

private:
  // The runs' current records, and a binary min-heap of the runs by (record, run): a
  // strict total order, so the merge's output is the same whatever the heap's layout. The
  // heap holds run numbers, so a step moves 4-byte entries, not records, and takes one
  // sift-down (the top's run advanced in place) rather than a pop and a push.
  class Heads {
  public:
    explicit Heads(Less less) : less_(less) {}
    // The runs read by `in`, from their first records.
    void start(std::vector<PackedReader<R>>& in) {
      rec_.assign(in.size(), R{});
      heap_.clear();
      for (std::size_t i = 0; i < in.size(); ++i)
        if (in[i].next(rec_[i])) heap_.push_back(static_cast<std::uint32_t>(i));
      for (std::size_t i = heap_.size() / 2; i-- > 0;) sift_down(i);
    }
    bool empty() const { return heap_.empty(); }
    const R& top() const { return rec_[heap_[0]]; }
    // The top's run moves on to its next record (or leaves the heap at its end).
    void advance(std::vector<PackedReader<R>>& in) {
      const std::uint32_t run = heap_[0];
      if (!in[run].next(rec_[run])) {
        heap_[0] = heap_.back();
        heap_.pop_back();
      }
      if (!heap_.empty()) sift_down(0);
    }

  private:
    bool before(std::uint32_t a, std::uint32_t b) const {
      if (less_(rec_[a], rec_[b])) return true;
      if (less_(rec_[b], rec_[a])) return false;
      return a < b;
    }
    void sift_down(std::size_t i) {
      const std::size_t n = heap_.size();
      const std::uint32_t x = heap_[i];
      for (;;) {
        std::size_t c = 2 * i + 1;
        if (c >= n) break;
        if (c + 1 < n && before(heap_[c + 1], heap_[c])) ++c;
        if (!before(heap_[c], x)) break;
        heap_[i] = heap_[c];
        i = c;
      }
      heap_[i] = x;
    }
    Less less_;
    std::vector<R> rec_;
    std::vector<std::uint32_t> heap_;
  };

  // Records sorted: by radix where the records' key prefixes their order.
  void sort_records(R* first, std::size_t n) const {
    if constexpr (HasRadixKey<R>::value && std::is_same_v<Less, std::less<R>>)
      radix_sort(first, first + n, less_);
    else
      tbb::parallel_sort(first, first + n, less_);
  }
  void sort_buffer() { sort_records(buffer_.data(), buffer_.size()); }

  void write_run(R* first, std::size_t n, const std::string& path) {
    sort_records(first, n);
    runs_.push_back(path);  // (removed with the others if the writing fails)
    PackedWriter<R>::write_all_records(path, first, n);
  }

  // The whole buffer as a run.
  void spill() {
    write_run(buffer_.data(), buffer_.size(), tmp_.unique(name_ + ".run"));
    buffer_.clear();
  }

  // Once the buffer has spilled whole, the rest of the input goes to its halves in turn:
  // one filled while the other is sorted and written on a thread of its own, so that the
  // pushes do not wait for the disk. The same memory, twice the runs. Not when metro may
  // use one thread only.
  void start_halves() {
    const std::size_t cap = buffer_.capacity();
    if (!by_halves_ || cap < 2 * kMinHalf ||
        tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism) < 2)
      return;
    buffer_.resize(cap);
    half_ = cap / 2;
    cur_ = fill_ = 0;
  }
  void spill_half() {
    join_background();
    R* first = buffer_.data() + cur_ * half_;
    const std::size_t n = fill_;
    pending_ = tmp_.unique(name_ + ".run");
    background_ = std::thread([this, first, n] {
      try {
        sort_records(first, n);
        PackedWriter<R>::write_all_records(pending_, first, n);
      } catch (...) {
        error_ = std::current_exception();
      }
    });
    cur_ ^= 1;
    fill_ = 0;
  }
  // The half being written, finished: its run listed (in the order of the input), its
  // error thrown here.
  void join_background() {
    if (!background_.joinable()) return;
    background_.join();
    runs_.push_back(pending_);
    if (error_) std::rethrow_exception(std::exchange(error_, nullptr));
  }

  // Merges the first `k` runs into one new run at the end of the list.
  void merge_front(std::size_t k) {
    std::vector<PackedReader<R>> in;
    std::size_t buf = merge_memory_ / (k + 1);
    for (std::size_t i = 0; i < k; ++i) in.emplace_back(runs_[i], buf);
    std::string path = tmp_.unique(name_ + ".merge");
    PackedWriter<R> out(path, buf);
    Heads heads(less_);
    heads.start(in);
    while (!heads.empty()) {
      out.push(heads.top());
      heads.advance(in);
    }
    out.close();
    in.clear();
    for (std::size_t i = 0; i < k; ++i) remove_tree(runs_[i]);
    runs_.erase(runs_.begin(), runs_.begin() + static_cast<std::ptrdiff_t>(k));
    runs_.push_back(path);
  }

  void open_merge() {
    merging_ = true;
    const std::size_t fan_in = std::max<std::size_t>(2, merge_memory_ / kMinReadBuffer);
    while (runs_.size() > fan_in) merge_front(fan_in);
    std::size_t buf = merge_memory_ / runs_.size();
    readers_.clear();
    for (std::size_t i = 0; i < runs_.size(); ++i) readers_.emplace_back(runs_[i], buf);
    heads_.start(readers_);
  }

  std::size_t memory_;
  TempDir& tmp_;
  std::string name_;
  Less less_;
  Heads heads_;
  std::vector<R> buffer_;
  static constexpr std::size_t kMinHalf = 4096;  // records
  bool by_halves_ = false;
  std::size_t half_ = 0, cur_ = 0, fill_ = 0;    // spilling by halves: records a half, the one filled, its fill
  std::thread background_;                       // writing the other half to pending_
  std::string pending_;
  std::exception_ptr error_;
  std::size_t pos_ = 0;
  std::uint64_t size_ = 0;
  bool finished_ = false;
  bool merging_ = false;
  std::size_t merge_memory_ = 0;
  std::vector<std::string> runs_;
  std::vector<PackedReader<R>> readers_;
};

}  // namespace metro
