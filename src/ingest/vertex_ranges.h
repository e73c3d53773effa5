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
// write and read of a corner's coordinates (12 bytes, float).

#include <oneapi/tbb/parallel_for.h>

#include <algorithm>
#include <cstdint>
#include <string>
#include <vector>

#include "metro/core/error.h"
#include "metro/core/temp_dir.h"
#include "metro/core/vec.h"
#include "metro/ingest/record_file.h"
#include "ingest/ingest_records.h"
#include "ingest/vertex_window.h"

namespace metro::detail {

template <class T>
struct RangePosition {
  T p[3];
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
  VertexRanges(std::uint64_t vertices, std::size_t memory_bytes, TempDir& tmp, std::string vertex_path)
      : vertices_(vertices),
        per_(std::max<std::uint64_t>(
            {1, memory_bytes / sizeof(RangePosition<T>), (vertices + kMaxRanges - 1) / kMaxRanges})),
        tmp_(tmp),
        vertex_path_(std::move(vertex_path)) {
    paths_.resize(static_cast<std::size_t>((vertices + per_ - 1) / per_));
  }
  ~VertexRanges() {
    readers_.clear();
    for (const std::string& p : paths_)
      if (!p.empty()) remove_tree(p);
  }
  VertexRanges(const VertexRanges&) = delete;
  VertexRanges& operator=(const VertexRanges&) = delete;

  std::size_t count() const { return paths_.size(); }

  // Every pass (pass, below), then the streams opened for the faces' pass in `buffer_bytes`
  // in all.
  template <class Corner, class Progress>
  void dereference(Spool<FaceRec>& spool, std::size_t buffer_bytes, Corner&& corner, Progress&& progress) {
    // One buffer of positions for every pass: its pages are touched once, not once a pass.
    std::vector<RangePosition<T>> pos;
    for (std::size_t p = 0; p < count(); ++p) pass(p, spool, pos, corner, progress);
    std::vector<RangePosition<T>>().swap(pos);
    open(buffer_bytes);
  }

  // The coordinates of the next corner outside the window, whose vertex is v.
  Vec3 next(std::uint32_t v) {
    if (v >= vertices_) throw IoError(vertex_path_ + ": vertex file shorter than expected");
    RangePosition<T> r;
    if (!readers_[static_cast<std::size_t>(v / per_)].next(r))
      throw InternalError("a vertex range's corners ended early");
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
  // vertex order, with its coordinates as the vertex file has them.
  template <class Corner, class Progress>
  void pass(std::size_t p, Spool<FaceRec>& spool, std::vector<RangePosition<T>>& pos, Corner&& corner,
            Progress&& progress) {
    const std::uint64_t lo = p * per_, hi = std::min(vertices_, lo + per_);
    // (of the coordinates' type: float only when every coordinate is a float, exactly)
    pos.resize(static_cast<std::size_t>(hi - lo));
    {
      RecordReader<Vec3> vertices(vertex_path_, std::size_t(1) << 20, lo, hi - lo);
      Vec3 q;
      for (RangePosition<T>& r : pos) {
        if (!vertices.next(q)) throw IoError(vertex_path_ + ": vertex file shorter than expected");
        r = {{static_cast<T>(q.x), static_cast<T>(q.y), static_cast<T>(q.z)}};
      }
    }
    std::vector<std::uint64_t> seen((pos.size() + 63) / 64, 0);  // a bit a vertex of the range
    paths_[p] = tmp_.unique("range");
    RecordWriter<RangePosition<T>> out(paths_[p], std::size_t(1) << 20);
    spool.finish(false);
    constexpr std::size_t kBlock = std::size_t(1) << 15, kPart = 1024, kAhead = 8;  // faces
    std::vector<FaceRec> block(kBlock);
    std::vector<std::size_t> at(kBlock / kPart + 1);
    std::vector<RangePosition<T>> gathered;
    auto outside = [&](const FaceRec& f, int k) { return !(f.in_window >> k & 1) && f.v[k] >= lo && f.v[k] < hi; };
    for (;;) {
      std::size_t n = 0;
      while (n < kBlock && spool.next(block[n])) ++n;
      if (n == 0) break;
      const std::size_t parts = (n + kPart - 1) / kPart;
      tbb::parallel_for(std::size_t(0), parts, [&](std::size_t q) {
        std::size_t c = 0;
        for (std::size_t i = q * kPart; i < std::min(n, (q + 1) * kPart); ++i)
          for (int k = 0; k < 3; ++k) c += outside(block[i], k);
        at[q + 1] = c;
      });
      at[0] = 0;
      for (std::size_t q = 0; q < parts; ++q) at[q + 1] += at[q];
      gathered.resize(at[parts]);
      tbb::parallel_for(std::size_t(0), parts, [&](std::size_t q) {
        const std::size_t i0 = q * kPart, i1 = std::min(n, i0 + kPart);
        auto fetch = [&](const FaceRec& f) {
          for (int k = 0; k < 3; ++k)
            if (outside(f, k)) __builtin_prefetch(&pos[f.v[k] - lo]);
        };
        for (std::size_t i = i0; i < std::min(i1, i0 + kAhead); ++i) fetch(block[i]);
        std::size_t w = at[q];
        for (std::size_t i = i0; i < i1; ++i) {
          if (i + kAhead < i1) fetch(block[i + kAhead]);
          for (int k = 0; k < 3; ++k) {
            if (!outside(block[i], k)) continue;
            const std::uint64_t x = block[i].v[k] - lo;
            gathered[w++] = pos[x];
            __atomic_fetch_or(&seen[x >> 6], std::uint64_t(1) << (x & 63), __ATOMIC_RELAXED);
          }
        }
      });
      for (const RangePosition<T>& r : gathered) out.push(r);
      progress(gathered.size());
    }
    out.close();
    for (std::uint64_t x = 0; x < pos.size(); ++x)
      if (seen[x >> 6] >> (x & 63) & 1) corner(static_cast<std::uint32_t>(lo + x), position(pos[x]));
  }

  // After the passes: the streams opened for the faces' pass, in `buffer_bytes` in all.
  void open(std::size_t buffer_bytes) {
    const std::size_t each = std::max<std::size_t>(buffer_bytes / std::max<std::size_t>(1, count()), 1 << 17);
    readers_.clear();
    readers_.reserve(count());
    for (const std::string& p : paths_) readers_.push_back(RecordReader<RangePosition<T>>::consuming(p, each));
  }
  static Vec3 position(const RangePosition<T>& r) {
    return {static_cast<double>(r.p[0]), static_cast<double>(r.p[1]), static_cast<double>(r.p[2])};
  }

  std::uint64_t vertices_, per_;
  TempDir& tmp_;
  std::string vertex_path_;
  std::vector<std::string> paths_;
  std::vector<RecordReader<RangePosition<T>>> readers_;
};

}  // namespace metro::detail
