#include "metro/ingest/union_find.h"

#include <unistd.h>

#include <algorithm>
#include <cerrno>

#include "metro/core/error.h"
#include "metro/core/temp_dir.h"

namespace metro {

PagedArray::PagedArray(std::uint64_t n, std::size_t cache_bytes, TempDir& tmp, const std::string& name) : n_(n) {
  if (n * sizeof(std::uint32_t) <= cache_bytes) {
    mem_.assign(n, 0);
    return;
  }
  file_ = true;
  path_ = tmp.unique(name);
  fd_ = open_for_write(path_, true);
  if (::ftruncate(fd_, static_cast<off_t>(n * sizeof(std::uint32_t))) != 0) throw IoError(errno_message(path_, errno));
  scratch_note(path_);
  std::size_t slots = std::max<std::size_t>(4, cache_bytes / (kPageWords * sizeof(std::uint32_t)));
  slots_.resize(slots);
  data_.assign(slots * kPageWords, 0);
  where_.assign(static_cast<std::size_t>((n + kPageWords - 1) / kPageWords), 0);
}

PagedArray::~PagedArray() {
  if (fd_ >= 0) {
    ::close(fd_);
    remove_tree(path_);
  }
}

std::uint32_t* PagedArray::page(std::uint64_t p, bool dirty) {
  if (p == last_page_) {
    Slot& s = slots_[last_slot_];
    s.dirty |= dirty;
    s.used = true;
    return data_.data() + last_slot_ * kPageWords;
  }
  std::size_t slot;
  if (where_[p]) {
    slot = where_[p] - 1;
  } else {
    // Clock: skip recently used slots once.
    for (;;) {
      Slot& s = slots_[hand_];
      if (s.page == ~std::uint64_t(0) || !s.used) break;
      s.used = false;
      hand_ = (hand_ + 1) % slots_.size();
    }
    slot = hand_;
    hand_ = (hand_ + 1) % slots_.size();
    Slot& s = slots_[slot];
    std::uint32_t* d = data_.data() + slot * kPageWords;
    if (s.page != ~std::uint64_t(0)) {
      if (s.dirty) {
        std::uint64_t first = s.page * kPageWords;
        std::size_t words = static_cast<std::size_t>(std::min<std::uint64_t>(kPageWords, n_ - first));
        pwrite_all(fd_, d, words * sizeof(std::uint32_t), first * sizeof(std::uint32_t), path_);
      }
      where_[s.page] = 0;
    }
    std::uint64_t first = p * kPageWords;
    std::size_t words = static_cast<std::size_t>(std::min<std::uint64_t>(kPageWords, n_ - first));
    pread_all(fd_, d, words * sizeof(std::uint32_t), first * sizeof(std::uint32_t), path_);
    ++reads_;
    s.page = p;
    s.dirty = false;
    where_[p] = static_cast<std::uint32_t>(slot + 1);
  }
  Slot& s = slots_[slot];
  s.dirty |= dirty;
  s.used = true;
  last_page_ = p;
  last_slot_ = slot;
  return data_.data() + slot * kPageWords;
}

std::uint64_t UnionFind::find(std::uint64_t x) {
  for (;;) {
    std::uint64_t p = parent(x);
    if (p == x) return x;
    std::uint64_t g = parent(p);
    if (g != p) set_parent(x, g);  // path halving
    x = g;
  }
}

void UnionFind::unite(std::uint64_t a, std::uint64_t b) {
  a = find(a);
  b = find(b);
  if (a == b) return;
  if (a > b) std::swap(a, b);
  set_parent(b, a);
}

std::uint64_t UnionFind::count_roots() {
  std::uint64_t roots = 0;
  for (std::uint64_t i = 0; i < parent_.size(); ++i) roots += parent_.get(i) == 0;
  return roots;
}

std::uint64_t ParityUnionFind::find(std::uint64_t x, bool& parity) {
  parity = false;
  for (;;) {
    std::uint32_t w = word_.get(x);
    if ((w & 0x7fffffffu) == 0) return x;
    std::uint64_t p = (w & 0x7fffffffu) - 1;
    bool px = w >> 31;
    std::uint32_t wp = word_.get(p);
    if ((wp & 0x7fffffffu) == 0) {
      parity ^= px;
      return p;
    }
    // Path halving: x skips to its grandparent, its parity relative to it is px ^ pp.
    std::uint64_t g = (wp & 0x7fffffffu) - 1;
    bool pp = wp >> 31;
    bool pg = px ^ pp;
    word_.set(x, static_cast<std::uint32_t>(g + 1) | (pg ? 0x80000000u : 0u));
    parity ^= pg;
    x = g;
  }
}

bool ParityUnionFind::unite(std::uint64_t a, std::uint64_t b, bool odd) {
  bool pa, pb;
  std::uint64_t ra = find(a, pa), rb = find(b, pb);
  if (ra == rb) {
    if ((pa ^ pb) != odd) conflict_ = true;
    return (pa ^ pb) == odd;
  }
  if (ra > rb) std::swap(ra, rb);
  bool rel = pa ^ pb ^ odd;
  word_.set(rb, static_cast<std::uint32_t>(ra + 1) | (rel ? 0x80000000u : 0u));
  return true;
}

}  // namespace metro
