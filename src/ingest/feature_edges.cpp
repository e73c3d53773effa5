#include "metro/ingest/feature_edges.h"

#include <cmath>
#include <cstring>
#include <tuple>

#include "metro/ingest/external_sort.h"

namespace metro {
namespace {

// A face's half-edge: its ends in lexicographic order, whether the face runs a -> b, the
// face and its unit normal (zero if degenerate).
struct HalfEdge {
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

struct HalfEdgeLess {
  bool operator()(const HalfEdge& x, const HalfEdge& y) const {
    if (!same_point(x.a, y.a)) return less_point(x.a, y.a);
    if (!same_point(x.b, y.b)) return less_point(x.b, y.b);
    if (x.face != y.face) return x.face < y.face;
    return x.forward < y.forward;
  }
};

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
  ExternalSorter<HalfEdge, HalfEdgeLess> sorter(memory_bytes, scratch, "feature-edges");
  std::vector<StoredTriangle> buffer;
  for_each_block(store, buffer, [&](std::uint64_t, const std::vector<StoredTriangle>& tris) {
    for (const StoredTriangle& t : tris) {
      const Vec3 c = cross(t.v[1] - t.v[0], t.v[2] - t.v[0]);
      const double len = norm(c);
      const Vec3 n = len > 0 ? c / len : Vec3();
      for (int k = 0; k < 3; ++k) {
        const Vec3& p = t.v[k];
        const Vec3& q = t.v[(k + 1) % 3];
        if (p == q) continue;  // no edge
        HalfEdge h;
        const bool fwd = std::tie(p.x, p.y, p.z) < std::tie(q.x, q.y, q.z);
        const Vec3& lo = fwd ? p : q;
        const Vec3& hi = fwd ? q : p;
        for (int a = 0; a < 3; ++a) {
          h.a[a] = lo[a];
          h.b[a] = hi[a];
          h.n[a] = n[a];
        }
        h.face = t.face;
        h.forward = fwd ? 1 : 0;
        sorter.push(h);
      }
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
