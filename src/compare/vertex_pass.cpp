#include "compare/vertex_pass.h"

#include <oneapi/tbb/blocked_range.h>
#include <oneapi/tbb/enumerable_thread_specific.h>
#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/parallel_invoke.h>
#include <oneapi/tbb/parallel_sort.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <future>
#include <numeric>
#include <optional>
#include <string>

#include "metro/core/cluster.h"
#include "metro/ingest/external_sort.h"
#include "metro/ingest/ingest.h"
#include "compare/vertex_stream.h"

namespace metro {
namespace {

// A triangle's corner: its position, its angle times its face's unit normal, its place.
// Packed: it is what the disk holds; read and written through memcpy only.
#pragma pack(push, 1)
struct CornerRec {
  std::uint64_t key;  // vertex_key of the position
  double p[3];
  double n[3];
  std::uint32_t place;  // the triangle's place in the store (faces are at most 2^32)
  std::uint8_t corner;
  bool operator<(const CornerRec& o) const {
    if (key != o.key) return key < o.key;
    for (int a = 0; a < 3; ++a)
      if (p[a] != o.p[a]) return p[a] < o.p[a];
    if (place != o.place) return place < o.place;
    return corner < o.corner;
  }
};
#pragma pack(pop)

constexpr std::size_t kVerticesPerBatch = std::size_t(1) << 14;  // located at once, on all threads
constexpr std::size_t kVerticesPerBlock = 64;                    // a block of the engine

// The sort key of a vertex at p: with bricks, its brick's place in the index's walk of
// them (NearestIndex::locality), so that the vertices are located brick after brick and
// each brick is read about once; else the Morton code of p. Equal positions have equal
// keys either way, so the corners of a vertex stay together.
std::uint64_t vertex_key(const Vec3& p, const Box3& box, const NearestIndex& index) {
  return index.parts() > 1 ? index.locality(p) : morton_key(p, box);
}

void push_corners(const StoredTriangle& t, std::uint64_t place, const Box3& box, const NearestIndex& index,
                  ExternalSorter<CornerRec>& corners) {
  Vec3 w[3];
  corner_weights(t, w);
  for (int k = 0; k < 3; ++k) {
    CornerRec r;
    r.key = vertex_key(t.v[k], box, index);
    for (int c = 0; c < 3; ++c) r.p[c] = t.v[k][c], r.n[c] = w[k][c];
    r.place = static_cast<std::uint32_t>(place);
    r.corner = static_cast<std::uint8_t>(k);
    corners.push(r);
  }
}

// The pivot's vertices in memory: positions welded through an open-addressing hash table,
// in the order of their first corner in the store (the Morton order of the faces'
// centroids, so that consecutive vertices are near one another), each pseudo-normal summed
// in store order, as the sorted corners sum it.
class VertexTable {
public:
  explicit VertexTable(std::uint64_t corners) {
    std::size_t cap = 1024;
    while (cap < corners / 2) cap *= 2;  // a closed mesh has about corners / 6 vertices
    slots_.assign(cap, 0);
    points_.reserve(corners / 5);
    normals_.reserve(corners / 5);
  }
  // Bytes it may come to hold for `corners` corners (each its own vertex): the vertices'
  // vectors at twice their size while they grow, and slots at most four a vertex.
  static std::uint64_t bytes_at_most(std::uint64_t corners) {
    return corners * (2 * 2 * sizeof(Vec3) + 4 * sizeof(std::uint32_t) + sizeof(Sample) + kOrderBytes);
  }
  // With bricks, each vertex's key and place while they are put in the bricks' order, and
  // then its place (vertices_in_memory).
  static constexpr std::size_t kOrderBytes = sizeof(std::pair<std::uint64_t, std::uint32_t>) + sizeof(std::uint32_t);
  // The corners p[0, n) with their contributions w[0, n), in order (their slots fetched
  // ahead: the table is far larger than the caches).
  void add(const Vec3* p, const Vec3* w, std::size_t n) {
    std::uint64_t h[kAhead];
    for (std::size_t k0 = 0; k0 < n; k0 += kAhead) {
      const std::size_t m = std::min(kAhead, n - k0);
      for (std::size_t k = 0; k < m; ++k) {
        h[k] = hash(p[k0 + k] + Vec3{0.0, 0.0, 0.0});
        __builtin_prefetch(&slots_[h[k] & (slots_.size() - 1)]);
      }
      for (std::size_t k = 0; k < m; ++k) add(p[k0 + k] + Vec3{0.0, 0.0, 0.0}, h[k], w[k0 + k]);
    }
  }
  const std::vector<Vec3>& points() const { return points_; }
  const std::vector<Vec3>& normals() const { return normals_; }

private:
  static constexpr std::size_t kAhead = 32;
  // q: the corner with -0.0 made 0.0 (p + 0.0), so that they are one coordinate.
  void add(const Vec3& q, std::uint64_t h, const Vec3& w) {
    std::size_t i = h & (slots_.size() - 1);
    while (std::uint32_t s = slots_[i]) {
      const Vec3& v = points_[s - 1];
      if (v.x == q.x && v.y == q.y && v.z == q.z) {
        normals_[s - 1] = normals_[s - 1] + w;
        return;
      }
      i = (i + 1) & (slots_.size() - 1);
    }
    points_.push_back(q);
    normals_.push_back(w);
    slots_[i] = static_cast<std::uint32_t>(points_.size());
    if (2 * points_.size() > slots_.size()) grow();
  }
  static std::uint64_t hash(const Vec3& q) { return position_hash(q); }
  void grow() {
    slots_.assign(2 * slots_.size(), 0);
    for (std::size_t v = 0; v < points_.size(); ++v) {
      std::size_t i = hash(points_[v]) & (slots_.size() - 1);
      while (slots_[i]) i = (i + 1) & (slots_.size() - 1);
      slots_[i] = static_cast<std::uint32_t>(v + 1);
    }
  }
  std::vector<std::uint32_t> slots_;  // a vertex's index + 1, 0 when empty
  std::vector<Vec3> points_;
  std::vector<Vec3> normals_;
};

struct ThreadMaxima {
  std::unique_ptr<NearestIndex::Scratch> scratch;
  std::vector<double> error;
  std::vector<NearestHit> hits;
  std::vector<Sample> points;  // the block's vertices that may raise a maximum
  std::vector<Vec3> normals;
  std::vector<std::uint32_t> begin;  // 0, 1, ..., kVerticesPerBlock: a sample a "face"
  NearestHit last;                   // the nearest face of the last vertex located
  double max[3] = {0, 0, 0};
  std::uint64_t tested = 0;
};

// The batch's vertices (samples of weight 0, one a "face", with their pseudo-normals) on
// all threads, in blocks of kVerticesPerBlock consecutive vertices. Only the maxima are
// wanted: a vertex whose distance to one face g (the last vertex's nearest) is at most
// the thread's maxima of both signs cannot raise either, and is not located. The bits
// are those of locating it: its distance is the least over the faces of the same
// closest_point computation, so at most its distance to g.
void locate_batch(const NearestIndex& index, SignFrom sign, double tile, const SampleFilter& filter,
                  const std::vector<Sample>& points,
                  const std::vector<Vec3>& normals, tbb::enumerable_thread_specific<ThreadMaxima>& tls) {
  const std::size_t n = points.size();
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, kVerticesPerBlock), [&](const tbb::blocked_range<std::size_t>& r) {
    ThreadMaxima& t = tls.local();
    for (std::size_t b0 = r.begin(); b0 < r.end(); b0 += kVerticesPerBlock) {
      const std::size_t m = std::min(kVerticesPerBlock, r.end() - b0);
      const double bar = std::min(t.max[SideAccumulator::positive], t.max[SideAccumulator::negative]);
      t.points.clear();
      t.normals.clear();
      if (bar > 0 && t.last.found()) {
        const PreparedTriangle g = index.triangle(t.last, *t.scratch);
        const double bar2 = bar * bar;
        for (std::size_t k = b0; k < b0 + m; ++k)
          if (!(closest_point(points[k].p, g).distance2 <= bar2)) {
            t.points.push_back(points[k]);
            t.normals.push_back(normals[k]);
          }
      } else {
        t.points.assign(points.begin() + static_cast<std::ptrdiff_t>(b0),
                        points.begin() + static_cast<std::ptrdiff_t>(b0 + m));
        t.normals.assign(normals.begin() + static_cast<std::ptrdiff_t>(b0),
                         normals.begin() + static_cast<std::ptrdiff_t>(b0 + m));
      }
      const std::size_t left = t.points.size();
      if (left == 0) continue;
      t.error.resize(left);
      t.hits.resize(left);
      // A vertex is a "face" of one sample, never larger than a tile: the engine reads no
      // triangle of the view.
      const SampleBlockView view{nullptr, left, t.points.data(), t.begin.data(), t.normals.data(), false, 0.0};
      index.signed_errors(view, sign, tile, *t.scratch, t.error.data(), t.tested, t.hits.data());
      t.last = t.hits[left - 1];
      for (std::size_t i = 0; i < left; ++i) {
        const double e = t.error[i];
        if (filter.active() && filter.flags(e, t.hits[i], index, *t.scratch)) continue;  // counted apart
        const int k = e > 0 ? SideAccumulator::positive : (e < 0 ? SideAccumulator::negative : SideAccumulator::zero);
        t.max[k] = std::max(t.max[k], std::fabs(e));
      }
    }
  });
}

// Locates the vertices in batches of kVerticesPerBatch; `next(points, normals)` appends
// the next ones (up to a batch) and says whether any remain. It runs on a thread of its own
// (one call at a time), ahead of the location.
template <class Next>
VertexMaxima locate_all(const NearestIndex& index, SignFrom sign, double tile, const SampleFilter& filter,
                        const Control& ctl, Next&& next) {
  tbb::enumerable_thread_specific<ThreadMaxima> tls([&] {
    ThreadMaxima t;
    t.scratch = index.make_scratch();
    t.begin.resize(kVerticesPerBlock + 1);
    std::iota(t.begin.begin(), t.begin.end(), 0u);
    return t;
  });
  VertexMaxima out;
  // Two batches: the next one made (welded, merged) on a thread of its own while this one
  // is located on the engine's.
  std::vector<Sample> points[2];
  std::vector<Vec3> normals[2];
  bool more = next(points[0], normals[0]);
  // Under mpirun every rank welds every vertex, and locates every N-th batch of them
  // (docs/distributed.md); the ranks' maxima are then merged (run_side).
  const auto ranks = static_cast<std::uint64_t>(Cluster::size()), me = static_cast<std::uint64_t>(Cluster::rank());
  std::uint64_t batch = 0;
  for (int at = 0;; at ^= 1) {
    std::future<bool> ahead;
    if (more)
      ahead = std::async(std::launch::async, [&, b = at ^ 1] {
        points[b].clear();
        normals[b].clear();
        return next(points[b], normals[b]);
      });
    if (batch++ % ranks == me) locate_batch(index, sign, tile, filter, points[at], normals[at], tls);
    out.evaluated += points[at].size();
    ctl.check();
    if (!ahead.valid()) break;
    more = ahead.get();
  }
  for (const ThreadMaxima& t : tls)
    for (int k = 0; k < 3; ++k) out.max[k] = std::max(out.max[k], t.max[k]);
  return out;
}

// Within the budget: the corners welded in a hash table.
VertexMaxima vertices_in_memory(const TriangleStore& pivot, const NearestIndex& index, SignFrom sign, double tile,
                                const SampleFilter& filter, const Control& ctl) {
  VertexTable table(3 * pivot.size());
  std::vector<StoredTriangle> tris;
  // A block's corners and their weights made on all threads while the block before is
  // added to the table (on one: the table is filled in block order, as by one thread).
  std::vector<Vec3> corners[2], weights[2];
  int at = 0;
  bool pending = false;
  auto add = [&](int b) { table.add(corners[b].data(), weights[b].data(), corners[b].size()); };
  for_each_block(pivot, tris, [&](std::uint64_t first, const std::vector<StoredTriangle>& block) {
    corners[at].resize(3 * block.size());
    weights[at].resize(3 * block.size());
    auto make = [&, b = at] {
      tbb::parallel_for(tbb::blocked_range<std::size_t>(0, block.size(), 1024), [&](const tbb::blocked_range<std::size_t>& r) {
        for (std::size_t f = r.begin(); f < r.end(); ++f) {
          corner_weights(block[f], &weights[b][3 * f]);
          for (int k = 0; k < 3; ++k) corners[b][3 * f + static_cast<std::size_t>(k)] = block[f].v[k];
        }
      });
    };
    if (pending) tbb::parallel_invoke([&] { add(at ^ 1); }, make);
    else make();
    pending = true;
    at ^= 1;
    ctl.update(first + block.size());
    ctl.check();
  });
  if (pending) add(at ^ 1);
  std::size_t done = 0;
  const std::vector<Vec3>& p = table.points();
  const std::vector<Vec3>& n = table.normals();
  // With bricks, the vertices taken in the order of their bricks in the index's walk
  // (vertex_key; ties in the table's order): each brick read about once, where the
  // table's order (the pivot's Morton curve) returns to a brick at every seam.
  std::vector<std::uint32_t> order;
  if (index.parts() > 1) {
    std::vector<std::pair<std::uint64_t, std::uint32_t>> keyed(p.size());
    tbb::parallel_for(std::size_t(0), p.size(), [&](std::size_t v) {
      keyed[v] = {index.locality(p[v]), static_cast<std::uint32_t>(v)};
    });
    tbb::parallel_sort(keyed.begin(), keyed.end());
    order.resize(p.size());
    for (std::size_t v = 0; v < p.size(); ++v) order[v] = keyed[v].second;
  }
  return locate_all(index, sign, tile, filter, ctl, [&](std::vector<Sample>& points, std::vector<Vec3>& normals) {
    const std::size_t m = std::min(kVerticesPerBatch, p.size() - done);
    for (std::size_t k = done; k < done + m; ++k) {
      const std::size_t v = order.empty() ? k : order[k];
      points.push_back({p[v], 0.0, -1, -1});
      normals.push_back(n[v]);
    }
    done += m;
    return done < p.size();
  });
}

// Beyond it: the corners sorted externally by vertex_key (the Morton order of their
// positions, or with bricks their bricks' order).
VertexMaxima vertices_sorted(const TriangleStore& pivot, const Box3& box, const NearestIndex& index, SignFrom sign,
                             double tile, const SampleFilter& filter, std::size_t memory, TempDir& tmp,
                             const Control& ctl) {
  ExternalSorter<CornerRec> corners(memory, tmp, "corners");
  std::vector<StoredTriangle> tris;
  for_each_block(pivot, tris, [&](std::uint64_t first, const std::vector<StoredTriangle>& block) {
    for (std::size_t i = 0; i < block.size(); ++i) push_corners(block[i], first + i, box, index, corners);
    ctl.update(first + block.size());
    ctl.check();
  });
  corners.finish();
  CornerRec r, prev;
  bool have = corners.next(r);
  return locate_all(index, sign, tile, filter, ctl, [&](std::vector<Sample>& points, std::vector<Vec3>& normals) {
    while (have && points.size() < kVerticesPerBatch) {
      // One vertex: the corners at one position, their contributions summed in order.
      prev = r;
      Vec3 n{r.n[0], r.n[1], r.n[2]};
      while ((have = corners.next(r)) && r.key == prev.key && r.p[0] == prev.p[0] && r.p[1] == prev.p[1] &&
             r.p[2] == prev.p[2])
        n = n + Vec3{r.n[0], r.n[1], r.n[2]};
      points.push_back({{prev.p[0] + 0.0, prev.p[1] + 0.0, prev.p[2] + 0.0}, 0.0, -1, -1});
      normals.push_back(n);
    }
    return have;
  });
}

// Beyond it, from a store that knows its order: welded in one pass in store order
// (vertex_stream.h), and located as they close; with bricks, sorted by vertex_key first
// (one record a vertex, not a corner). Empty when the store's keys are out of order.
struct VertexRec {  // a welded vertex, by vertex_key; packed, through memcpy only
  std::uint64_t key;
  double p[3];
  double n[3];
  bool operator<(const VertexRec& o) const {
    if (key != o.key) return key < o.key;
    for (int a = 0; a < 3; ++a)
      if (p[a] != o.p[a]) return p[a] < o.p[a];
    return false;
  }
};
static_assert(sizeof(VertexRec) == 56);

std::optional<VertexMaxima> vertices_streamed(const TriangleStore& pivot, const Box3& box, const NearestIndex& index,
                                              SignFrom sign, double tile, const SampleFilter& filter,
                                              std::size_t memory, TempDir& tmp, const Control& ctl,
                                              VertexPassResult& result) {
  const bool bricks = index.parts() > 1;
  VertexStream stream(pivot, bricks ? memory / 2 : memory, tmp, ctl);
  if (!stream.ordered()) return std::nullopt;
  std::vector<Vec3> p, n;
  std::optional<VertexMaxima> out;
  if (!bricks) {
    out = locate_all(index, sign, tile, filter, ctl, [&](std::vector<Sample>& points, std::vector<Vec3>& normals) {
      p.clear();
      const bool more = stream.next(p, normals, kVerticesPerBatch);
      for (const Vec3& q : p) points.push_back({q, 0.0, -1, -1});
      return more;
    });
  } else {
    ExternalSorter<VertexRec> sorted(memory / 2, tmp, "vertices");
    for (bool more = true; more;) {
      p.clear();
      n.clear();
      more = stream.next(p, n, kVerticesPerBatch);
      for (std::size_t k = 0; k < p.size(); ++k) {
        VertexRec r;
        r.key = vertex_key(p[k], box, index);
        for (int a = 0; a < 3; ++a) r.p[a] = p[k][a], r.n[a] = n[k][a];
        sorted.push(r);
      }
    }
    sorted.finish();
    VertexRec r;
    out = locate_all(index, sign, tile, filter, ctl, [&](std::vector<Sample>& points, std::vector<Vec3>& normals) {
      bool have = true;
      while (points.size() < kVerticesPerBatch && (have = sorted.next(r))) {
        points.push_back({{r.p[0], r.p[1], r.p[2]}, 0.0, -1, -1});
        normals.push_back({r.n[0], r.n[1], r.n[2]});
      }
      return have;
    });
  }
  result.window_peak = stream.window_peak();
  result.spilled = stream.spilled();
  return out;
}

}  // namespace

bool vertices_fit_in_memory(std::uint64_t faces, std::size_t memory) {
  const std::uint64_t corners = 3 * faces;
  return corners < (std::uint64_t(1) << 31) && VertexTable::bytes_at_most(corners) <= memory;
}

VertexPassResult evaluate_vertices(const TriangleStore& pivot, const Box3& box, const NearestIndex& index,
                                   SignFrom sign, double tile, std::size_t memory, TempDir& tmp, const Control& ctl,
                                   const char* what, const SampleFilter& filter) {
  const VertexPath path = vertices_fit_in_memory(pivot.size(), memory) ? VertexPath::table
                          : pivot.order_frame()                        ? VertexPath::stream
                                                                       : VertexPath::sort;
  return evaluate_vertices_by(path, pivot, box, index, sign, tile, memory, tmp, ctl, what, filter);
}

VertexPassResult evaluate_vertices_by(VertexPath path, const TriangleStore& pivot, const Box3& box,
                                      const NearestIndex& index, SignFrom sign, double tile, std::size_t memory,
                                      TempDir& tmp, const Control& ctl, const char* what, const SampleFilter& filter) {
  VertexPassResult r;
  const std::string phase = std::string(what) + ": vertices";
  if (path == VertexPath::stream && !pivot.order_frame()) path = VertexPath::sort;
  if (path == VertexPath::stream) {
    ctl.begin(phase, 2 * pivot.size(), "faces");
    const std::optional<VertexMaxima> m = vertices_streamed(pivot, box, index, sign, tile, filter, memory, tmp, ctl, r);
    ctl.end();
    if (m) {
      r.maxima = *m;
      r.path = VertexPath::stream;
      return r;
    }
    path = VertexPath::sort;
  }
  ctl.begin(phase, pivot.size(), "faces");
  r.maxima = path == VertexPath::table ? vertices_in_memory(pivot, index, sign, tile, filter, ctl)
                                       : vertices_sorted(pivot, box, index, sign, tile, filter, memory, tmp, ctl);
  r.path = path;
  ctl.end();
  return r;
}

}  // namespace metro
