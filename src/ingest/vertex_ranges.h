#pragma once
// The dereference of an indexed mesh by ranges of vertices (ingest.cpp's second pass),
// for a file whose faces refer to vertices far from the vertex window (vertex_window.h)
// so often that the corners outside it outgrow their sort's memory: a shuffled file.
// Private to the ingest stage.
//
// Such corners would take two external sorts: by vertex, to be joined with the vertex
// file, then by face with their coordinates (12 and 24 bytes a corner, float). Instead
// the first pass stops sorting them as soon as the first sort would spill, and the
// vertices are cut in ranges whose positions fill the memory of those two sorts: pass p
// loads range p's positions from the vertex file, reads the faces' spool through and
// writes the coordinates of each corner outside the window whose vertex is in range p to
// stream p (a file of them, not packed: they hardly compress), in face order. The faces'
// pass reads the spool once more and takes such a corner's coordinates from the next
// record of its vertex's range: the same corners with the same coordinates in the same
// order as the sort by face gave, so nothing after the dereference changes. Cost: a read
// of the spool (13 bytes a face) and of a range of the vertex file a range, a random
// access a corner into a range held in memory (on all threads, fetched ahead), and one
// write and read of a corner's coordinates (12 bytes, float). Renumbered (Renumbering,
// below), every corner takes that way, the window's too, with its vertex's new number
// (16 bytes).

#include <oneapi/tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstring>
#include <string>
#include <type_traits>
#include <vector>

#include "metro/core/error.h"
#include "metro/core/temp_dir.h"
#include "metro/core/vec.h"
#include "metro/ingest/record_file.h"
#include "ingest/ingest_records.h"
#include "ingest/topology.h"
#include "ingest/vertex_window.h"

namespace metro::detail {

template <class T>
struct RangePosition {
  T p[3];
};
template <class T>
struct RangeVertex {  // renumbered: a vertex's position, new number and faces' count, one cache line
  T p[3];
  std::uint32_t id, faces;
};
#pragma pack(push, 1)
template <class T>
struct RangeCorner {  // renumbered: a corner's record in its range's stream, its vertex's new number and coordinates
  std::uint32_t id;
  T p[3];
};
#pragma pack(pop)

// The vertices numbered in the order of their first reference (FaceRec's bits 3 to 5),
// in the passes: a file in scan order whose vertices are shuffled (metro_gen --shuffle)
// then refers to vertices near the front of the new numbers, as one in scan order does, and
// its stars take the star window (star_window.h) instead of their external sort. The
// passes give each corner its vertex's new number, from which the window's rule is
// applied: a corner lagging `star_window` or more behind the front (the number of vertices
// referred to so far) makes its vertex nonlocal; `lag_max` is the largest lag of the
// others. Their faces' counts give the census that the stars would give (StarCensus: the
// most faces of three distinct vertices at one vertex, and the vertex of the lowest file
// number with that many), in file numbers.
struct Renumbering {
  std::uint64_t star_window = 0;
  std::vector<std::uint64_t>* nonlocal = nullptr;  // by new number, a bit each
  std::uint64_t lag_max = 0;
  StarCensus census;
};

// The first pass's part: each face's corners that are the first reference to their vertex
// in the file get their bit 3 + k (a bit a vertex seen). Complete when every corner's
// vertex was in the file before it (else, as when faces come first, no renumbering).
class FirstReferences {
public:
  void grow(std::uint64_t vertices) { seen_.resize((vertices + 63) / 64, 0); }
  void mark(FaceRec& f, std::uint64_t available) {
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t v = f.v[k];
      if (v >= available) {
        complete_ = false;
        continue;
      }
      std::uint64_t& w = seen_[v >> 6];
      const std::uint64_t bit = std::uint64_t(1) << (v & 63);
      if (!(w & bit)) f.in_window |= static_cast<std::uint8_t>(8u << k);
      w |= bit;
    }
  }
  // A face's words loaded ahead of its mark (a shuffled file's vertices are all over the
  // bits: a cache miss a corner otherwise).
  static constexpr std::size_t kAhead = 16;
  void prefetch(const std::vector<std::array<std::uint32_t, 3>>& faces, std::size_t i, std::uint64_t available) const {
    if (i + kAhead >= faces.size()) return;
    for (std::uint32_t v : faces[i + kAhead])
      if (v < available) __builtin_prefetch(&seen_[v >> 6], 1);
  }
  bool complete() const { return complete_; }
  void release() { std::vector<std::uint64_t>().swap(seen_); }

private:
  std::vector<std::uint64_t> seen_;
  bool complete_ = true;
};

// The most ranges (each a file and, in the faces' pass, a reader): the first pass takes the
// ranges only while the vertices so far need no more, counted as doubles. Past them (a
// file whose vertices come after its faces, under a budget far below the mesh) a range
// holds more than the memory given.
constexpr std::uint64_t kMaxRanges = 64;
inline std::uint64_t ranges_for(std::uint64_t vertices, std::size_t memory_bytes, std::size_t position_bytes) {
  const std::uint64_t per = std::max<std::uint64_t>(1, memory_bytes / position_bytes);
  return (vertices + per - 1) / per;
}

template <class T>
class VertexRanges {
public:
  // Ranges of `vertices` whose positions take at most `memory_bytes` each (at most
  // kMaxRanges of them).
  // With `renumbering`, every corner of a range's vertices (those in the window too) goes to
  // its stream with its vertex's new number, and a range's vertices take 8 bytes more.
  VertexRanges(std::uint64_t vertices, std::size_t memory_bytes, TempDir& tmp, std::string vertex_path,
               Renumbering* renumbering = nullptr)
      : vertices_(vertices),
        per_(std::max<std::uint64_t>({1, memory_bytes / (renumbering ? sizeof(RangeVertex<T>) : sizeof(RangePosition<T>)),
                                      (vertices + kMaxRanges - 1) / kMaxRanges})),
        tmp_(tmp),
        vertex_path_(std::move(vertex_path)),
        rn_(renumbering) {
    paths_.resize(static_cast<std::size_t>((vertices + per_ - 1) / per_));
  }
  ~VertexRanges() {
    readers_.clear();
    numbered_readers_.clear();
    for (const std::string& p : paths_)
      if (!p.empty()) remove_tree(p);
  }
  VertexRanges(const VertexRanges&) = delete;
  VertexRanges& operator=(const VertexRanges&) = delete;

  std::size_t count() const { return paths_.size(); }
  bool renumbered() const { return rn_ != nullptr; }

  // Every pass (pass, below), then the streams opened for the faces' pass in `buffer_bytes`
  // in all.
  template <class Corner, class Progress>
  void dereference(Spool<FaceRec>& spool, std::size_t buffer_bytes, Corner&& corner, Progress&& progress) {
    // One buffer of positions for every pass: its pages are touched once, not once a pass.
    if (rn_) {
      std::vector<RangeVertex<T>> pos;
      for (std::size_t p = 0; p < count(); ++p) pass(p, spool, pos, corner, progress);
    } else {
      std::vector<RangePosition<T>> pos;
      for (std::size_t p = 0; p < count(); ++p) pass(p, spool, pos, corner, progress);
    }
    open(buffer_bytes);
  }

  // The coordinates of the next corner outside the window, whose vertex is v.
  Vec3 next(std::uint32_t v) {
    RangePosition<T> r;
    if (!readers_[range_of(v)].next(r)) throw InternalError("a vertex range's corners ended early");
    return position(r);
  }
  // Renumbered: the coordinates of the next corner whose vertex is v, and its new number.
  Vec3 next_numbered(std::uint32_t v, std::uint32_t& id) {
    RangeCorner<T> r;
    if (!numbered_readers_[range_of(v)].next(r)) throw InternalError("a vertex range's corners ended early");
    id = r.id;
    return position(r);
  }

private:
  // Pass p, the range's positions loaded into `pos`: the spool read from its start (not
  // consumed), a block of faces at a time, the coordinates of each corner outside the
  // window whose vertex is in range p written to the range's stream in face order (the
  // block's parts gathered on all threads, each such corner's position fetched ahead: the
  // range's positions are touched at random, a cache miss a corner that the prefetches
  // overlap); progress(corners) after each block; then
  // corner(v, position) once for each vertex of the range that such a corner refers to, in
  // vertex order, with its coordinates as the vertex file has them. Renumbered (Slot
  // RangeVertex<T>, else RangePosition<T>): every corner of the range's vertices goes to
  // the stream with its vertex's new number (the first references counted as the passes
  // go: each part of a block starts at the count of the parts before it), the window's
  // rule is applied to the new numbers (Renumbering), and each vertex's faces of three
  // distinct vertices are counted, for the census after the pass.
  std::size_t range_of(std::uint32_t v) const {
    if (v >= vertices_) throw IoError(vertex_path_ + ": vertex file shorter than expected");
    return static_cast<std::size_t>(v / per_);
  }
  template <class Slot, class Corner, class Progress>
  void pass(std::size_t p, Spool<FaceRec>& spool, std::vector<Slot>& pos, Corner&& corner, Progress&& progress) {
    const std::uint64_t lo = p * per_, hi = std::min(vertices_, lo + per_);
    // (of the coordinates' type: float only when every coordinate is a float, exactly)
    pos.resize(static_cast<std::size_t>(hi - lo));
    {
      RecordReader<Vec3> vertices(vertex_path_, std::size_t(1) << 20, lo, hi - lo);
      Vec3 q;
      for (Slot& r : pos) {
        if (!vertices.next(q)) throw IoError(vertex_path_ + ": vertex file shorter than expected");
        r = Slot{};
        r.p[0] = static_cast<T>(q.x), r.p[1] = static_cast<T>(q.y), r.p[2] = static_cast<T>(q.z);
      }
    }
    std::vector<std::uint64_t> seen((pos.size() + 63) / 64, 0);  // a bit a vertex of the range
    constexpr bool renumbered = std::is_same_v<Slot, RangeVertex<T>>;
    using Out = std::conditional_t<renumbered, RangeCorner<T>, RangePosition<T>>;
    paths_[p] = tmp_.unique("range");
    RecordWriter<Out> out(paths_[p], std::size_t(1) << 20);
    spool.finish(false);
    constexpr std::size_t kBlock = std::size_t(1) << 15, kPart = 1024, kAhead = 8;  // faces
    std::vector<FaceRec> block(kBlock);
    std::vector<std::size_t> at(kBlock / kPart + 1);
    std::vector<std::uint64_t> front(kBlock / kPart + 1), lag(kBlock / kPart);  // renumbered
    std::vector<Out> gathered;
    std::uint64_t numbered = 0;  // renumbered: the vertices referred to before the block
    auto in_range = [&](std::uint32_t v) { return v >= lo && v < hi; };
    auto outside = [&](const FaceRec& f, int k) { return !(f.in_window >> k & 1) && in_range(f.v[k]); };
    auto wanted = [&](const FaceRec& f, int k) { return renumbered ? in_range(f.v[k]) : outside(f, k); };
    for (;;) {
      std::size_t n = 0;
      while (n < kBlock && spool.next(block[n])) ++n;
      if (n == 0) break;
      const std::size_t parts = (n + kPart - 1) / kPart;
      tbb::parallel_for(std::size_t(0), parts, [&](std::size_t q) {
        std::size_t c = 0, firsts = 0;
        for (std::size_t i = q * kPart; i < std::min(n, (q + 1) * kPart); ++i)
          for (int k = 0; k < 3; ++k) {
            c += wanted(block[i], k);
            if constexpr (renumbered) firsts += first_reference(block[i], k);
          }
        at[q + 1] = c;
        front[q + 1] = firsts;
      });
      at[0] = 0;
      front[0] = numbered;
      for (std::size_t q = 0; q < parts; ++q) at[q + 1] += at[q], front[q + 1] += front[q];
      numbered = front[parts];
      gathered.resize(at[parts]);
      // (renumbered: each vertex's first reference numbers it, before any part reads it)
      if constexpr (renumbered)
        tbb::parallel_for(std::size_t(0), parts, [&](std::size_t q) {
          std::uint64_t c = front[q];
          for (std::size_t i = q * kPart; i < std::min(n, (q + 1) * kPart); ++i)
            for (int k = 0; k < 3; ++k)
              if (first_reference(block[i], k)) {
                if (in_range(block[i].v[k])) pos[block[i].v[k] - lo].id = static_cast<std::uint32_t>(c);
                ++c;
              }
        });
      tbb::parallel_for(std::size_t(0), parts, [&](std::size_t q) {
        const std::size_t i0 = q * kPart, i1 = std::min(n, i0 + kPart);
        auto fetch = [&](const FaceRec& f) {
          for (int k = 0; k < 3; ++k)
            if (wanted(f, k)) __builtin_prefetch(&pos[f.v[k] - lo], renumbered ? 1 : 0);
        };
        for (std::size_t i = i0; i < std::min(i1, i0 + kAhead); ++i) fetch(block[i]);
        std::size_t w = at[q];
        std::uint64_t c = front[q], most = 0;
        for (std::size_t i = i0; i < i1; ++i) {
          if (i + kAhead < i1) fetch(block[i + kAhead]);
          const FaceRec& f = block[i];
          const bool distinct = f.v[0] != f.v[1] && f.v[1] != f.v[2] && f.v[0] != f.v[2];
          for (int k = 0; k < 3; ++k) {
            if constexpr (renumbered) c += first_reference(f, k);
            if (!wanted(f, k)) continue;
            const std::uint64_t x = f.v[k] - lo;
            Out& g = gathered[w++];
            std::memcpy(g.p, pos[x].p, sizeof g.p);
            if constexpr (renumbered) {
              g.id = pos[x].id;
              const std::uint64_t behind = c - 1 - g.id;  // (c: the front, past this corner)
              if (behind >= rn_->star_window)
                __atomic_fetch_or(&(*rn_->nonlocal)[g.id >> 6], std::uint64_t(1) << (g.id & 63), __ATOMIC_RELAXED);
              else
                most = std::max(most, behind);
              if (distinct) __atomic_fetch_add(&pos[x].faces, 1u, __ATOMIC_RELAXED);
            }
            if (outside(f, k)) __atomic_fetch_or(&seen[x >> 6], std::uint64_t(1) << (x & 63), __ATOMIC_RELAXED);
          }
        }
        lag[q] = most;
      });
      if constexpr (renumbered)
        for (std::size_t q = 0; q < parts; ++q) rn_->lag_max = std::max(rn_->lag_max, lag[q]);
      for (const Out& r : gathered) out.push(r);
      progress(gathered.size());
    }
    out.close();
    for (std::uint64_t x = 0; x < pos.size(); ++x) {
      if (seen[x >> 6] >> (x & 63) & 1) corner(static_cast<std::uint32_t>(lo + x), position(pos[x]));
      if constexpr (renumbered)
        if (pos[x].faces > 0) rn_->census.add(pos[x].faces, static_cast<std::uint32_t>(lo + x));
    }
  }

  // After the passes: the streams opened for the faces' pass, in `buffer_bytes` in all.
  void open(std::size_t buffer_bytes) {
    const std::size_t each = std::max<std::size_t>(buffer_bytes / std::max<std::size_t>(1, count()), 1 << 17);
    for (const std::string& p : paths_) {
      if (rn_) numbered_readers_.push_back(RecordReader<RangeCorner<T>>::consuming(p, each));
      else readers_.push_back(RecordReader<RangePosition<T>>::consuming(p, each));
    }
  }
  template <class Slot>
  static Vec3 position(const Slot& r) {
    return {static_cast<double>(r.p[0]), static_cast<double>(r.p[1]), static_cast<double>(r.p[2])};
  }

  std::uint64_t vertices_, per_;
  TempDir& tmp_;
  std::string vertex_path_;
  std::vector<std::string> paths_;
  std::vector<RecordReader<RangePosition<T>>> readers_;
  std::vector<RecordReader<RangeCorner<T>>> numbered_readers_;  // renumbered
  Renumbering* rn_;
};

}  // namespace metro::detail
