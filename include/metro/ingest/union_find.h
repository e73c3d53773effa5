#pragma once
// Disk-backed union-find structures for the connected components and the orientability
// of meshes larger than RAM.
//
// PagedArray<uint32_t> keeps an array of n words in memory when it fits `cache_bytes`,
// and otherwise in a (sparse, zero-initialised) file read and written through an LRU-ish
// (clock) cache of 64 KiB pages. Union-find touches the array where the faces it links
// are, so feeding it edges in face order (as the ingest does) keeps the cache warm on
// meshes whose faces are stored coherently, as scans are.
//
// Both structures link the larger root under the smaller and halve paths on find: the
// result (which faces are joined, whether an orientation exists) does not depend on the
// order of the unions.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "metro/core/temp_dir.h"

namespace metro {

class PagedArray {
public:
  static constexpr std::size_t kPageWords = 16384;  // 64 KiB pages

  // n words, all zero.
  PagedArray(std::uint64_t n, std::size_t cache_bytes, TempDir& tmp, const std::string& name);
  ~PagedArray();
  PagedArray(const PagedArray&) = delete;
  PagedArray& operator=(const PagedArray&) = delete;

  std::uint32_t get(std::uint64_t i) {
    if (!file_) return mem_[i];
    return page(i / kPageWords, false)[i % kPageWords];
  }
  void set(std::uint64_t i, std::uint32_t v) {
    if (!file_) {
      mem_[i] = v;
      return;
    }
    page(i / kPageWords, true)[i % kPageWords] = v;
  }
  std::uint64_t size() const { return n_; }
  bool on_disk() const { return file_; }
  std::uint64_t page_reads() const { return reads_; }

private:
  std::uint32_t* page(std::uint64_t p, bool dirty);

  std::uint64_t n_;
  bool file_ = false;
  std::vector<std::uint32_t> mem_;
  // disk mode
  std::string path_;
  int fd_ = -1;
  struct Slot {
    std::uint64_t page = ~std::uint64_t(0);
    bool dirty = false;
    bool used = false;
  };
  std::vector<Slot> slots_;
  std::vector<std::uint32_t> data_;  // slots_.size() * kPageWords
  std::vector<std::uint32_t> where_;  // by page: its slot + 1, 0 if not cached
  std::size_t hand_ = 0;
  std::uint64_t last_page_ = ~std::uint64_t(0);
  std::size_t last_slot_ = 0;
  std::uint64_t reads_ = 0;
};

// Plain union-find over elements 0..n-1 (faces joined through shared edges).
class UnionFind {
public:
  UnionFind(std::uint64_t n, std::size_t cache_bytes, TempDir& tmp, const std::string& name)
      : parent_(n, cache_bytes, tmp, name) {}
  std::uint64_t find(std::uint64_t x);
  void unite(std::uint64_t a, std::uint64_t b);
  // Number of sets among the elements for which `member(i)` is true... all elements here.
  std::uint64_t count_roots();

private:
  // Word 0 means "root"; otherwise the parent is word - 1.
  std::uint64_t parent(std::uint64_t x) {
    std::uint32_t w = parent_.get(x);
    return w == 0 ? x : w - 1;
  }
  void set_parent(std::uint64_t x, std::uint64_t p) { parent_.set(x, p == x ? 0 : static_cast<std::uint32_t>(p + 1)); }
  PagedArray parent_;
};

// Union-find with parity: unite(a, b, odd) records that the orientations of a and b must
// differ (odd) or agree (!odd); a constraint that contradicts the earlier ones is a
// conflict, which makes the mesh non-orientable.
class ParityUnionFind {
public:
  ParityUnionFind(std::uint64_t n, std::size_t cache_bytes, TempDir& tmp, const std::string& name)
      : word_(n, cache_bytes, tmp, name) {}
  // Returns false on a conflict.
  bool unite(std::uint64_t a, std::uint64_t b, bool odd);
  bool consistent() const { return !conflict_; }

private:
  // Bit 31: parity relative to the parent; bits 0-30: parent + 1, or 0 for a root.
  std::uint64_t find(std::uint64_t x, bool& parity);
  PagedArray word_;
  bool conflict_ = false;
};

}  // namespace metro
