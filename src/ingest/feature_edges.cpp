#include "metro/ingest/feature_edges.h"

#include <oneapi/tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <tuple>

#include "metro/ingest/external_sort.h"
#include "metro/ingest/ingest.h"

namespace metro {
namespace {

// A face's half-edge: the Morton key of its edge's midpoint (in the store's frame), its
// ends in lexicographic order, whether the face runs a -> b, the face and its unit normal
// (zero if degenerate). Sorted by key first: the edges come out in space-filling order
// (the out-of-core parts of feature_side.cpp are then parts of space), and the sort is a
// radix sort (radix_sort.h).
struct HalfEdge {
  std::uint64_t key;
  double a[3], b[3];
  double n[3];
  std::uint32_t face;
  std::uint32_t forward;  // the face's winding runs a -> b
};

bool less_point(const double* p, const double* q) {
  return std::tie(p[0], p[1], p[2]) < std::tie(q[0], q[1], q[2]);
}
bool same_point(const double* p, const double* q) { return p[0] == q[0] && p[1] == q[1] && p[2] == q[2]; }
bool same_edge(const HalfEdge& x, const HalfEdge& y) { return same_point(x.a, y.a) && same_point(x.b, y.b); }

std::uint64_t radix_key(const HalfEdge& h) { return h.key; }

bool operator<(const HalfEdge& x, const HalfEdge& y) {
  if (x.key != y.key) return x.key < y.key;
  if (!same_point(x.a, y.a)) return less_point(x.a, y.a);
  if (!same_point(x.b, y.b)) return less_point(x.b, y.b);
  if (x.face != y.face) return x.face < y.face;
  return x.forward < y.forward;
}

// Whether the edge of the half-edges [e, e + k) (one edge, sorted) is a feature.
bool is_feature(const HalfEdge* e, std::size_t k, double cos_crease) {
  if (k != 2) return true;  // a boundary (1) or a non-manifold edge (3 or more)
  const HalfEdge& x = e[0];
  const HalfEdge& y = e[1];
  const double lx = x.n[0] * x.n[0] + x.n[1] * x.n[1] + x.n[2] * x.n[2];
  const double ly = y.n[0] * y.n[0] + y.n[1] * y.n[1] + y.n[2] * y.n[2];
  if (!(lx > 0 && ly > 0)) return false;  // a degenerate face has no angle
  double c = (x.n[0] * y.n[0] + x.n[1] * y.n[1] + x.n[2] * y.n[2]) / std::sqrt(lx * ly);
  if (x.forward == y.forward) c = -c;  // wound against each other: one normal turned over
  return c <= cos_crease;
}

}  // namespace

std::size_t feature_record_bytes() { return sizeof(HalfEdge); }

std::uint64_t for_each_feature_edge(const TriangleStore& store, double crease_angle, std::size_t memory_bytes,
                                    TempDir& scratch, const Control& control,
                                    const std::function<void(const std::vector<FeatureSegment>&)>& visit) {
  ExternalSorter<HalfEdge> sorter(memory_bytes, scratch, "feature-edges");
  std::vector<StoredTriangle> buffer;
  // The frame of the keys: the store's order frame, else its triangles' box (a pass more).
  Box3 frame;
  if (store.order_frame()) {
    frame = *store.order_frame();
  } else {
    for_each_block(store, buffer, [&](std::uint64_t, const std::vector<StoredTriangle>& tris) {
      for (const StoredTriangle& t : tris)
        for (const Vec3& v : t.v) frame.add(v);
    });
  }
  // Records made on all threads, 8,192 triangles at a time (three records each, `used`
  // marking those that are edges; 2 MB), then pushed in order.
  constexpr std::size_t kPart = 8192;
  std::vector<HalfEdge> recs(3 * kPart);
  std::vector<std::uint8_t> used(3 * kPart);
  for_each_block(store, buffer, [&](std::uint64_t, const std::vector<StoredTriangle>& tris) {
    for (std::size_t t0 = 0; t0 < tris.size(); t0 += kPart) {
      const std::size_t m = std::min(kPart, tris.size() - t0);
      std::fill(used.begin(), used.begin() + 3 * m, 0);
      tbb::parallel_for(std::size_t(0), m, [&](std::size_t i) {
        const StoredTriangle& t = tris[t0 + i];
        const Vec3 c = cross(t.v[1] - t.v[0], t.v[2] - t.v[0]);
        const double len = norm(c);
        const Vec3 n = len > 0 ? c / len : Vec3();
        for (int k = 0; k < 3; ++k) {
          const Vec3& p = t.v[k];
          const Vec3& q = t.v[(k + 1) % 3];
          if (p == q) continue;  // no edge
          HalfEdge& h = recs[3 * i + k];
          const bool fwd = std::tie(p.x, p.y, p.z) < std::tie(q.x, q.y, q.z);
          const Vec3& lo = fwd ? p : q;
          const Vec3& hi = fwd ? q : p;
          for (int a = 0; a < 3; ++a) {
            h.a[a] = lo[a];
            h.b[a] = hi[a];
            h.n[a] = n[a];
          }
          h.key = morton_key((lo + hi) * 0.5, frame);  // (the same bits from either face)
          h.face = t.face;
          h.forward = fwd ? 1 : 0;
          used[3 * i + k] = 1;
        }
      });
      for (std::size_t r = 0; r < 3 * m; ++r)
        if (used[r]) sorter.push(recs[r]);
    }
    control.check();
  });
  sorter.finish();
  const double cos_crease = std::cos(crease_angle * M_PI / 180.0);
  std::vector<HalfEdge> edge;  // the half-edges of one edge
  std::vector<FeatureSegment> out;
  out.reserve(kFeatureBlock);
  std::uint64_t count = 0;
  auto settle = [&] {
    if (edge.empty() || !is_feature(edge.data(), edge.size(), cos_crease)) return;
    const HalfEdge& e = edge.front();
    out.push_back({{e.a[0], e.a[1], e.a[2]}, {e.b[0], e.b[1], e.b[2]}});
    ++count;
    if (out.size() == kFeatureBlock) {
      visit(out);
      out.clear();
      control.check();
    }
  };
  HalfEdge h;
  while (sorter.next(h)) {
    if (!edge.empty() && !same_edge(edge.front(), h)) {
      settle();
      edge.clear();
    }
    edge.push_back(h);
  }
  settle();
  if (!out.empty()) visit(out);
  return count;
}

}  // namespace metro
