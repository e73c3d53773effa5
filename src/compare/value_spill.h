#pragma once
// ValueSpill: a side's samples' errors and weights, kept for its percentiles when there is
// no run file to read them back from: in memory up to a cap, beyond it in a temporary file
// (16 bytes a sample), read back in passes (percentiles.h).

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "metro/accumulate/percentiles.h"
#include "metro/core/temp_dir.h"
#include "metro/ingest/record_file.h"

namespace metro {

struct ErrorWeight {
  double e, w;
};

class ValueSpill {
public:
  ValueSpill(TempDir& tmp, std::size_t memory_cap) : tmp_(tmp), cap_(std::max<std::size_t>(1, memory_cap / 16)) {}
  ValueSpill(const ValueSpill&) = delete;
  ValueSpill& operator=(const ValueSpill&) = delete;
  ~ValueSpill() {
    if (file_.path().empty()) return;
    try {  // (a temporary file: its removal's failure is not the run's)
      file_.close();
      remove_tree(file_.path());
    } catch (...) {
    }
  }

  // Room for `n` values, the side's most (within the cap): reserved, not touched, so that
  // the values are never copied to a larger buffer as they come.
  void reserve(std::uint64_t n) {
    if (in_memory()) mem_.reserve(static_cast<std::size_t>(std::min<std::uint64_t>(n, cap_)));
  }

  // Whether the values are all in memory (a pass over them is cheap).
  bool in_memory() const { return file_.path().empty(); }

  void append(const std::vector<ErrorWeight>& v) {
    if (!file_.path().empty()) {
      file_.push(v.data(), v.size());
      return;
    }
    if (mem_.size() + v.size() <= cap_) {
      mem_.insert(mem_.end(), v.begin(), v.end());
      return;
    }
    file_.open(tmp_.unique("values"), std::size_t(1) << 20);
    file_.push(mem_.data(), mem_.size());
    file_.push(v.data(), v.size());
    std::vector<ErrorWeight>().swap(mem_);
  }

  // After the last append: passes over every (e, w).
  SamplePass pass() {
    if (!file_.path().empty()) file_.close();
    return [this](const std::function<void(const double*, const double*, std::size_t)>& visit) {
      std::vector<double> e, w;
      auto block = [&](const ErrorWeight* p, std::size_t n) {
        e.resize(n);
        w.resize(n);
        for (std::size_t i = 0; i < n; ++i) e[i] = p[i].e, w[i] = p[i].w;
        visit(e.data(), w.data(), n);
      };
      if (file_.path().empty()) {
        for (std::size_t i = 0; i < mem_.size(); i += kBlock) block(mem_.data() + i, std::min(kBlock, mem_.size() - i));
        return;
      }
      RecordReader<ErrorWeight> r(file_.path(), std::size_t(1) << 20);
      std::size_t n = 0;
      while (const auto* p = r.next_block(n)) block(p, n);
    };
  }

private:
  static constexpr std::size_t kBlock = std::size_t(1) << 16;
  TempDir& tmp_;
  std::size_t cap_;
  std::vector<ErrorWeight> mem_;
  RecordWriter<ErrorWeight> file_;
};

}  // namespace metro
