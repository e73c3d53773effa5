#pragma once
// The pivot's vertices welded in one pass over its store, in the store's order (the Morton
// order of the faces' centroids), in a window of the vertices still open: the vertex pass's
// way beyond its hash table's budget, with no sort of the corners (vertex_pass.h).
//
// A vertex v is closed once no face still to come can hold it. A face g holding v has its
// centroid c within its reach of v on each axis (|c - v|, as computed); the first pass over
// the store finds the faces' reach: the largest R_0 of all but the (up to) `kLongFaces`
// longest faces, and at each corner of those the largest reach of the ones it is a corner
// of, R_v. morton_key is nondecreasing in each coordinate, so key(c) <= key(u) for
// u = v + max(R_0, R_v) rounded upwards: once the store's keys pass key(u), v is closed and
// given out.
//
// When the window is full, the quarter of its vertices that would stay open longest are
// spilled: each one's sum so far goes to an external sort (by position, then store order)
// and its position to a Bloom filter; from then on a corner whose position is not open but
// may have been spilled goes to the sort too. Every position's corners are thus a prefix
// summed in the window and a rest in the sort, and the sort, drained at the end, folds the
// rest onto the prefix in store order. A pseudo-normal is the left fold of its corners'
// contributions in store order, however it was split, as the table and the corners' sort
// sum it: the same bits.
//
// The positions are shared among parts by their hash, one part a thread: each part has its
// window, Bloom filter and spill, and welds its own positions from every block of faces,
// in store order, while the other parts weld theirs. A position's corners are all in one
// part, so its fold is the same; only the order in which vertices are given out depends
// on the parts, and nothing downstream does.

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <memory>
#include <vector>

#include "metro/core/control.h"
#include "metro/core/temp_dir.h"
#include "metro/core/vec.h"
#include "metro/ingest/external_sort.h"
#include "metro/ingest/triangle_store.h"

namespace metro {

// A hash of a position's bits (-0.0 made 0.0 first, by the caller).
inline std::uint64_t position_hash(const Vec3& q) {
  std::uint64_t b[3];
  std::memcpy(b, &q.x, sizeof(double));
  std::memcpy(b + 1, &q.y, sizeof(double));
  std::memcpy(b + 2, &q.z, sizeof(double));
  std::uint64_t h = b[0] * 0x9E3779B97F4A7C15ull ^ b[1] * 0xC2B2AE3D27D4EB4Full ^ b[2] * 0x165667B19E3779F9ull;
  h ^= h >> 29;
  h *= 0xBF58476D1CE4E5B9ull;
  return h ^ (h >> 32);
}

// std::nextafter(x, +infinity), inline (the window's closing keys take six a vertex).
inline double next_up(double x) {
  if (!(x < INFINITY)) return x;  // +infinity, NaN
  if (x == 0) return std::numeric_limits<double>::denorm_min();
  std::uint64_t b;
  std::memcpy(&b, &x, sizeof b);
  b = x > 0 ? b + 1 : b - 1;
  std::memcpy(&x, &b, sizeof b);
  return x;
}

// The angle of each corner of t times t's unit normal: what each corner adds to its
// vertex's pseudo-normal.
void corner_weights(const StoredTriangle& t, Vec3 w[3]);

class VertexStream {
public:
  // The first pass: the faces' reach (the store must know its order frame). Progress on
  // `ctl` from 0 to the store's size; the second pass (next) from there to twice it. The
  // spill's sort takes a quarter of `memory` and `tmp`, the window the rest; `parts` the
  // parts (0: as many as the threads metro may use, at most 8).
  VertexStream(const TriangleStore& pivot, std::size_t memory, TempDir& tmp, const Control& ctl, std::size_t parts = 0);
  ~VertexStream();
  VertexStream(const VertexStream&) = delete;
  VertexStream& operator=(const VertexStream&) = delete;
  // Whether the store's keys were in order in the first pass (else the caller sorts).
  bool ordered() const { return ordered_; }
  // Appends closed vertices (welded positions, -0.0 made 0.0, and their pseudo-normals),
  // a block of faces at a time, until `want` more or the end; false once every vertex has
  // been given.
  bool next(std::vector<Vec3>& points, std::vector<Vec3>& normals, std::size_t want);
  // The most vertices open at once (the parts' most, summed).
  std::size_t window_peak() const;
  // Records spilled: open vertices evicted and corners of spilled positions.
  std::uint64_t spilled() const;
  // Bytes a vertex open in the window may take (the budget's unit).
  static constexpr std::size_t kBytesAVertex = 160;
  // Faces whose reach does not count in R_0 (at most; fewer in a small budget).
  static constexpr std::size_t kLongFaces = std::size_t(1) << 16;

private:
  class Part;
  void read_block();
  std::uint64_t done_key(const Vec3& q, std::uint64_t h) const;
  const Vec3* marked(const Vec3& q, std::uint64_t h) const;

  const TriangleStore& store_;
  const Control& ctl_;
  Box3 frame_;
  Vec3 reach0_;
  bool ordered_ = true;
  std::vector<Vec3> marked_points_;          // the long faces' corners
  std::vector<Vec3> marked_reach_;           // each one's largest reach of a long face
  std::vector<std::uint32_t> marked_slots_;  // their hash table (index + 1, 0 empty)
  std::vector<std::uint64_t> marked_filter_;  // and a Bloom filter of them (two bits each)
  std::size_t marked_word(std::uint64_t h) const { return (h >> 40) & (marked_filter_.size() - 1); }
  static std::uint64_t marked_bits(std::uint64_t h) {
    return std::uint64_t(1) << (h >> 20 & 63) | std::uint64_t(1) << (h >> 26 & 63);
  }
  std::uint64_t next_first_ = 0;             // the store's next block
  std::vector<StoredTriangle> block_;
  std::vector<Vec3> weights_;          // a block's corners' contributions
  std::vector<std::uint64_t> hashes_;  // and their positions' hashes (-0.0 made 0.0)
  std::vector<std::uint64_t> keys_;    // a block's faces' keys
  std::vector<std::unique_ptr<Part>> parts_;
  bool ended_ = false;        // every face welded, the spills being drained
  std::size_t draining_ = 0;  // the part being drained
};

}  // namespace metro
