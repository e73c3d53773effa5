// The pivot's vertices welded in store order (vertex_stream.h).

#include "compare/vertex_stream.h"

#include <oneapi/tbb/blocked_range.h>
#include <oneapi/tbb/global_control.h>
#include <oneapi/tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>

#include "metro/ingest/ingest.h"

namespace metro {
namespace {

// The centroid as the ingest computes it for the store's key (topology.h).
Vec3 centroid(const StoredTriangle& t) { return (t.v[0] + t.v[1] + t.v[2]) / 3.0; }

Vec3 reach_of(const StoredTriangle& t, const Vec3& c) {
  Vec3 r{0, 0, 0};
  for (int k = 0; k < 3; ++k)
    for (int a = 0; a < 3; ++a) r[a] = std::max(r[a], std::fabs(c[a] - t.v[k][a]));
  return r;
}

// Each face of `b`: its store key in `frame`; with `reach`, its reach; with `weights`, its
// corners' contributions and their positions' hashes (-0.0 made 0.0). On all threads.
void keys_of(const std::vector<StoredTriangle>& b, const Box3& frame, std::vector<std::uint64_t>& keys,
             std::vector<Vec3>* reach, std::vector<Vec3>* weights, std::vector<std::uint64_t>* hashes) {
  keys.resize(b.size());
  if (reach) reach->resize(b.size());
  if (weights) weights->resize(3 * b.size());
  if (hashes) hashes->resize(3 * b.size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, b.size(), 2048), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t f = r.begin(); f < r.end(); ++f) {
      const Vec3 c = centroid(b[f]);
      keys[f] = morton_key(c, frame);
      if (reach) (*reach)[f] = reach_of(b[f], c);
      if (weights) corner_weights(b[f], &(*weights)[3 * f]);
      if (hashes)
        for (std::size_t k = 0; k < 3; ++k) (*hashes)[3 * f + k] = position_hash(b[f].v[k] + Vec3{0.0, 0.0, 0.0});
    }
  });
}

constexpr std::size_t kFirstSlots = 1024;
constexpr std::size_t kLeastOpen = 256;  // the window's size in the least budget

}  // namespace

void corner_weights(const StoredTriangle& t, Vec3 w[3]) {
  const Vec3 u = cross(t.v[1] - t.v[0], t.v[2] - t.v[0]);
  const double len = norm(u);
  const Vec3 n = len > 0 ? u / len : Vec3{};
  for (int k = 0; k < 3; ++k) {
    const Vec3 a = t.v[(k + 1) % 3] - t.v[k], b = t.v[(k + 2) % 3] - t.v[k];
    w[k] = n * std::atan2(norm(cross(a, b)), dot(a, b));
  }
}

// One part's window, Bloom filter and spill: the positions whose hash falls to it.
class VertexStream::Part {
public:
  Part(const VertexStream& vs, std::size_t cap, std::size_t bloom_bytes, std::size_t spill_memory, TempDir& tmp)
      : vs_(vs), cap_(cap) {
    bloom_words_ = 128;
    while (bloom_words_ * 2 * sizeof(std::uint64_t) <= bloom_bytes) bloom_words_ *= 2;
    spill_ = std::make_unique<ExternalSorter<SpillRec>>(spill_memory, tmp, "vertex-spill");
    slots_.assign(kFirstSlots, 0);
  }
  // Its corners of the block's `n` faces, the first of which is face `first` of the store.
  void weld(std::size_t n, std::uint64_t first, std::size_t self, std::size_t parts);
  // Every face welded: the open vertices given out, the spill's drain begun.
  void end();
  // Gives out up to `want` spilled positions; false once all are.
  bool drain(std::size_t want);
  std::vector<Vec3> out_p, out_n;  // vertices given out, not yet taken
  std::size_t peak = 0;
  std::uint64_t spilled = 0;

private:
  // One cache line: a corner's probe reads p and writes n and seq. (The key beyond which
  // no face holds p is in the heap.)
  struct alignas(64) Entry {
    Vec3 p, n;
    std::uint64_t seq;  // its last corner: 3 x the face's place + the corner
    std::uint64_t hash;
  };
  // A spilled record (packed; through memcpy only): an evicted vertex's sum so far, or
  // one corner of a spilled position; by position, then store order.
#pragma pack(push, 1)
  struct SpillRec {
    std::uint64_t key;  // morton_key of p in the frame
    double p[3];
    double n[3];
    std::uint64_t seq;
    bool operator<(const SpillRec& o) const {
      if (key != o.key) return key < o.key;
      for (int a = 0; a < 3; ++a)
        if (p[a] != o.p[a]) return p[a] < o.p[a];
      return seq < o.seq;
    }
  };
#pragma pack(pop)
  void add(const Vec3& q, const Vec3& w, std::uint64_t seq, std::uint64_t h);
  void spill(const Vec3& q, const Vec3& n, std::uint64_t seq);
  void evict();
  void erase(std::uint32_t e);
  void give(std::uint32_t e);
  void pop();
  // Gives out every open vertex that no face of key `key` or later holds.
  void pop_before(std::uint64_t key) {
    while (!heap_.empty() && heap_.front().first < key) pop();
  }
  void grow();
  // A position's word of the Bloom filter and its two bits there (one cache miss a test).
  std::size_t bloom_word(std::uint64_t h) const {
    return (h >> 32 | h << 32) * 0x9E3779B97F4A7C15ull & (bloom_.size() - 1);
  }
  static std::uint64_t bloom_bits(std::uint64_t h) {
    return std::uint64_t(1) << (h & 63) | std::uint64_t(1) << (h >> 6 & 63);
  }
  bool maybe_spilled(std::uint64_t h) const {
    if (bloom_.empty()) return false;  // (none evicted yet: the filter is made at the first eviction)
    const std::uint64_t b = bloom_bits(h);
    return (bloom_[bloom_word(h)] & b) == b;
  }
  // Loads ahead the slot of the corner `h` and the entry of the corner `h2` (linear
  // probing: most probes end in their home slot's line).
  void prefetch(std::uint64_t h, std::uint64_t h2) const {
    const std::size_t mask = slots_.size() - 1;
    __builtin_prefetch(&slots_[h & mask]);
    if (const std::uint32_t s = slots_[h2 & mask]) __builtin_prefetch(pool_.data() + (s - 1));
    if (!bloom_.empty()) __builtin_prefetch(&bloom_[bloom_word(h)]);
  }

  const VertexStream& vs_;
  std::size_t cap_;  // the most open vertices
  std::vector<Entry> pool_;
  std::vector<std::uint32_t> free_;
  std::vector<std::uint32_t> own_;  // the block's corners of this part
  std::vector<std::uint32_t> slots_;  // open vertices by position: pool index + 1, 0 empty
  std::vector<std::pair<std::uint64_t, std::uint32_t>> heap_;  // (done, pool index), least first
  std::size_t open_ = 0;
  std::vector<std::uint64_t> bloom_;
  std::size_t bloom_words_ = 0;  // its size once made
  std::unique_ptr<ExternalSorter<SpillRec>> spill_;
  bool have_ = false;
  SpillRec head_;  // the sort's next record while draining
};

VertexStream::VertexStream(const TriangleStore& pivot, std::size_t memory, TempDir& tmp, const Control& ctl,
                           std::size_t parts)
    : store_(pivot), ctl_(ctl), frame_(*pivot.order_frame()) {
  if (parts == 0)
    parts = std::clamp<std::size_t>(tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism), 1, 8);
  // A quarter for the spill's sort, a sixteenth for the Bloom filter, the rest the window;
  // each shared among the parts.
  const std::size_t cap = std::max<std::size_t>(memory / 16 * 11 / kBytesAVertex, kLeastOpen);
  for (std::size_t k = 0; k < parts; ++k)
    parts_.push_back(std::make_unique<Part>(*this, std::max<std::size_t>(cap / parts, 1), memory / 16 / parts,
                                            memory / 4 / parts, tmp));
  // The longest faces, least first (a heap), and the reach of all the others.
  struct Long {
    double m;
    Vec3 r;
    Vec3 v[3];
  };
  const auto longer = [](const Long& a, const Long& b) { return a.m > b.m; };
  const std::size_t most =
      std::min<std::size_t>(std::clamp<std::size_t>(memory / 16384, 256, kLongFaces), pivot.size() / 16 + 1);
  std::vector<Long> longest;
  Vec3 r0{0, 0, 0};
  std::uint64_t prev = 0;
  std::vector<StoredTriangle> tris;
  std::vector<std::uint64_t> keys;
  std::vector<Vec3> reach;
  for_each_block(pivot, tris, [&](std::uint64_t first, const std::vector<StoredTriangle>& b) {
    keys_of(b, frame_, keys, &reach, nullptr, nullptr);
    for (std::size_t f = 0; f < b.size(); ++f) {
      if (keys[f] < prev) ordered_ = false;
      prev = keys[f];
      const Vec3& r = reach[f];
      const Long l{std::max({r.x, r.y, r.z}), r, {b[f].v[0], b[f].v[1], b[f].v[2]}};
      if (longest.size() < most) {
        longest.push_back(l);
        std::push_heap(longest.begin(), longest.end(), longer);
      } else if (l.m > longest.front().m) {
        r0 = max(r0, longest.front().r);
        std::pop_heap(longest.begin(), longest.end(), longer);
        longest.back() = l;
        std::push_heap(longest.begin(), longest.end(), longer);
      } else {
        r0 = max(r0, r);
      }
    }
    ctl_.update(first + b.size());
    ctl_.check();
  });
  reach0_ = r0;
  std::size_t n = kFirstSlots;
  while (n < 6 * longest.size()) n *= 2;
  marked_slots_.assign(n, 0);
  for (const Long& l : longest)
    for (const Vec3& v : l.v) {
      const Vec3 q = v + Vec3{0.0, 0.0, 0.0};
      const std::uint64_t h = position_hash(q);
      if (const Vec3* r = marked(q, h)) {
        marked_reach_[static_cast<std::size_t>(r - marked_reach_.data())] = max(*r, l.r);
        continue;
      }
      std::size_t i = h & (n - 1);
      while (marked_slots_[i]) i = (i + 1) & (n - 1);
      marked_points_.push_back(q);
      marked_reach_.push_back(l.r);
      marked_slots_[i] = static_cast<std::uint32_t>(marked_points_.size());
    }
  // Their filter: 16 bits a corner, in L2, where the table's lines are not.
  std::size_t words = 64;
  while (words * 4 < marked_points_.size()) words *= 2;
  marked_filter_.assign(words, 0);
  for (const Vec3& q : marked_points_) {
    const std::uint64_t h = position_hash(q);
    marked_filter_[marked_word(h)] |= marked_bits(h);
  }
}

VertexStream::~VertexStream() = default;

const Vec3* VertexStream::marked(const Vec3& q, std::uint64_t h) const {
  const std::size_t mask = marked_slots_.size() - 1;
  for (std::size_t i = h & mask; marked_slots_[i]; i = (i + 1) & mask) {
    const Vec3& p = marked_points_[marked_slots_[i] - 1];
    if (p.x == q.x && p.y == q.y && p.z == q.z) return &marked_reach_[marked_slots_[i] - 1];
  }
  return nullptr;
}

// key(u) for u >= q + R on each axis in real arithmetic: R a reach as computed (its face's
// |c - v| rounded to nearest, at most 2^-52 relative below the real one), raised by 2^-40
// and the sum by two ulps.
std::uint64_t VertexStream::done_key(const Vec3& q, std::uint64_t h) const {
  const std::uint64_t b = marked_bits(h);
  const Vec3* m = (marked_filter_[marked_word(h)] & b) == b ? marked(q, h) : nullptr;
  const Vec3 r = m ? max(reach0_, *m) : reach0_;
  Vec3 u;
  for (int a = 0; a < 3; ++a) {
    const double s = q[a] + r[a] * (1.0 + 0x1p-40);
    u[a] = next_up(next_up(s));
  }
  return morton_key(u, frame_);
}

void VertexStream::read_block() {
  const std::uint64_t n = std::min<std::uint64_t>(kStoreBlock, store_.size() - next_first_);
  store_.read(next_first_, static_cast<std::size_t>(n), block_);
  keys_of(block_, frame_, keys_, nullptr, &weights_, &hashes_);
  next_first_ += n;
  ctl_.update(store_.size() + next_first_);
  ctl_.check();
}

void VertexStream::Part::spill(const Vec3& q, const Vec3& n, std::uint64_t seq) {
  SpillRec r;
  r.key = morton_key(q, vs_.frame_);
  for (int a = 0; a < 3; ++a) r.p[a] = q[a], r.n[a] = n[a];
  r.seq = seq;
  spill_->push(r);
  ++spilled;
}

void VertexStream::Part::add(const Vec3& q, const Vec3& w, std::uint64_t seq, std::uint64_t h) {
  std::size_t mask = slots_.size() - 1, i = h & mask;
  for (; slots_[i]; i = (i + 1) & mask) {
    Entry& e = pool_[slots_[i] - 1];
    if (e.p.x == q.x && e.p.y == q.y && e.p.z == q.z) {
      e.n = e.n + w;
      e.seq = seq;
      return;
    }
  }
  // Not open: the rest of a spilled position (or, rarely, a Bloom filter's false positive,
  // all of whose corners then go to the sort, the first one included), else a new vertex.
  if (maybe_spilled(h)) {
    spill(q, w, seq);
    return;
  }
  if (open_ >= cap_) {
    evict();
    mask = slots_.size() - 1;
    for (i = h & mask; slots_[i];) i = (i + 1) & mask;
  }
  std::uint32_t idx;
  if (!free_.empty()) {
    idx = free_.back();
    free_.pop_back();
  } else {
    idx = static_cast<std::uint32_t>(pool_.size());
    pool_.emplace_back();
  }
  pool_[idx] = {q, w, seq, h};
  slots_[i] = idx + 1;
  heap_.emplace_back(vs_.done_key(q, h), idx);
  std::push_heap(heap_.begin(), heap_.end(), std::greater<>());
  peak = std::max(peak, ++open_);
  if (2 * open_ > slots_.size()) grow();
}

// The quarter of the open vertices with the latest keys of closing, to the spill.
void VertexStream::Part::evict() {
  const std::size_t n = heap_.size() / 4 + 1;
  if (bloom_.empty()) bloom_.assign(bloom_words_, 0);
  std::nth_element(heap_.begin(), heap_.begin() + static_cast<std::ptrdiff_t>(n - 1), heap_.end(), std::greater<>());
  // (heap_[0, n) now holds the n latest, ties broken by index: deterministic.)
  for (std::size_t k = 0; k < n; ++k) {
    const std::uint32_t e = heap_[k].second;
    const Entry& x = pool_[e];
    spill(x.p, x.n, x.seq);
    bloom_[bloom_word(x.hash)] |= bloom_bits(x.hash);
    erase(e);
  }
  heap_.erase(heap_.begin(), heap_.begin() + static_cast<std::ptrdiff_t>(n));
  std::make_heap(heap_.begin(), heap_.end(), std::greater<>());
}

void VertexStream::Part::grow() {
  std::vector<std::uint32_t> old(2 * slots_.size(), 0);
  old.swap(slots_);
  const std::size_t mask = slots_.size() - 1;
  for (std::uint32_t s : old)
    if (s) {
      std::size_t i = pool_[s - 1].hash & mask;
      while (slots_[i]) i = (i + 1) & mask;
      slots_[i] = s;
    }
}

// Takes vertex e out of the table (linear probing's backward shift: each later entry of
// the cluster moves into the hole unless its home lies cyclically in (hole, entry]).
void VertexStream::Part::erase(std::uint32_t e) {
  const std::size_t mask = slots_.size() - 1;
  std::size_t i = pool_[e].hash & mask;
  while (slots_[i] != e + 1) i = (i + 1) & mask;
  for (std::size_t j = i;;) {
    j = (j + 1) & mask;
    if (!slots_[j]) break;
    const std::size_t k = pool_[slots_[j] - 1].hash & mask;
    const bool stays = i <= j ? (i < k && k <= j) : (i < k || k <= j);
    if (!stays) {
      slots_[i] = slots_[j];
      i = j;
    }
  }
  slots_[i] = 0;
  free_.push_back(e);
  --open_;
}

void VertexStream::Part::give(std::uint32_t e) {
  out_p.push_back(pool_[e].p);
  out_n.push_back(pool_[e].n);
  erase(e);
}

void VertexStream::Part::pop() {
  std::pop_heap(heap_.begin(), heap_.end(), std::greater<>());
  const std::uint32_t e = heap_.back().second;
  heap_.pop_back();
  give(e);
}

void VertexStream::Part::weld(std::size_t n, std::uint64_t first, std::size_t self, std::size_t parts) {
  // This part's corners of the block, in store order; each one's slot and entry loaded
  // ahead (the table's lines are far apart: a probe waits on memory otherwise).
  own_.clear();
  for (std::size_t c = 0; c < 3 * n; ++c) {
    const std::uint64_t h = vs_.hashes_[c];
    if (parts == 1 || ((h >> 32) * parts >> 32) == self) own_.push_back(static_cast<std::uint32_t>(c));
  }
  constexpr std::size_t kSlotAhead = 16, kEntryAhead = 8;
  const std::size_t m = own_.size();
  std::size_t face = n;  // the face whose key the heap was last popped to
  for (std::size_t i = 0; i < m; ++i) {
    if (i + kSlotAhead < m) prefetch(vs_.hashes_[own_[i + kSlotAhead]], vs_.hashes_[own_[i + kEntryAhead]]);
    const std::size_t c = own_[i], f = c / 3;
    // Every face from here on has a key of at least this one's. (The faces between two of
    // this part's corners add nothing here, so popping at this part's faces alone gives
    // out the same vertices before each corner, in the same order.)
    if (f != face) {
      face = f;
      pop_before(vs_.keys_[f]);
    }
    add(vs_.block_[f].v[c % 3] + Vec3{0.0, 0.0, 0.0}, vs_.weights_[c], 3 * first + c, vs_.hashes_[c]);
  }
  if (n > 0) pop_before(vs_.keys_[n - 1]);
}

void VertexStream::Part::end() {
  while (!heap_.empty()) pop();
  std::vector<Entry>().swap(pool_);
  std::vector<std::uint32_t>().swap(slots_);
  std::vector<std::uint32_t>().swap(free_);
  std::vector<std::pair<std::uint64_t, std::uint32_t>>().swap(heap_);
  std::vector<std::uint64_t>().swap(bloom_);
  spill_->finish();
  have_ = spill_->next(head_);
}

// The spilled positions, each folded in store order: its records are consecutive in the
// sort, the window's sum so far (if any) first.
bool VertexStream::Part::drain(std::size_t want) {
  for (std::size_t given = 0; have_ && given < want; ++given) {
    const SpillRec first = head_;
    Vec3 n{first.n[0], first.n[1], first.n[2]};
    while ((have_ = spill_->next(head_)) && head_.key == first.key && head_.p[0] == first.p[0] &&
           head_.p[1] == first.p[1] && head_.p[2] == first.p[2])
      n = n + Vec3{head_.n[0], head_.n[1], head_.n[2]};
    out_p.push_back({first.p[0], first.p[1], first.p[2]});
    out_n.push_back(n);
  }
  return have_;
}

std::size_t VertexStream::window_peak() const {
  std::size_t n = 0;
  for (const auto& p : parts_) n += p->peak;
  return n;
}

std::uint64_t VertexStream::spilled() const {
  std::uint64_t n = 0;
  for (const auto& p : parts_) n += p->spilled;
  return n;
}

bool VertexStream::next(std::vector<Vec3>& points, std::vector<Vec3>& normals, std::size_t want) {
  const std::size_t goal = points.size() + want;
  const std::size_t np = parts_.size();
  const auto collect = [&] {
    for (const auto& p : parts_) {
      points.insert(points.end(), p->out_p.begin(), p->out_p.end());
      normals.insert(normals.end(), p->out_n.begin(), p->out_n.end());
      p->out_p.clear();
      p->out_n.clear();
    }
  };
  const auto each_part = [&](auto&& f) {
    if (np == 1) f(std::size_t(0));
    else tbb::parallel_for(std::size_t(0), np, f);
  };
  while (!ended_) {
    if (points.size() >= goal) return true;
    if (next_first_ == store_.size()) {
      each_part([&](std::size_t k) { parts_[k]->end(); });
      ended_ = true;
    } else {
      read_block();
      const std::uint64_t first = next_first_ - block_.size();
      each_part([&](std::size_t k) { parts_[k]->weld(block_.size(), first, k, np); });
    }
    collect();
  }
  for (; draining_ < np; ++draining_) {
    if (points.size() >= goal) return true;
    const bool more = parts_[draining_]->drain(goal - points.size());
    collect();
    if (more) return true;
  }
  return false;
}

}  // namespace metro
