// The only translation unit that includes OpenVDB (its headers are slow to compile).

#include "metro/face_grid.h"

#include <openvdb/openvdb.h>
#include <openvdb/tree/ValueAccessor.h>

#include <algorithm>
#include <cmath>
#include <queue>

namespace metro {

using CellTree = openvdb::tree::Tree4<std::uint32_t, 5, 4, 3>::Type;
using RootT = CellTree::RootNodeType;
using Internal5 = RootT::ChildNodeType;
using Internal4 = Internal5::ChildNodeType;
using LeafT = CellTree::LeafNodeType;
using Accessor = openvdb::tree::ValueAccessor<const CellTree, false>;

struct FaceGrid::Impl {
  CellTree tree{std::numeric_limits<std::uint32_t>::max()};
};

class FaceGrid::Scratch {
public:
  explicit Scratch(const FaceGrid& g) : acc(g.impl_->tree), stamp(g.tris_.size(), 0) {}
  Accessor acc;
  std::vector<std::uint32_t> stamp;
  std::uint32_t query = 0;
  struct Entry {
    double d2;
    int level;  // 3: Internal5, 2: Internal4, 1: leaf, 0: cell
    const void* node;
    std::uint32_t cell;
    bool operator>(const Entry& o) const { return d2 > o.d2; }
  };
  std::vector<Entry> heap;
  std::vector<std::pair<double, std::uint32_t>> cells;
  std::vector<std::pair<double, const void*>> leaves;

  // Starts a query: a fresh stamp value (stamps are reset when the counter wraps).
  void begin() {
    if (++query == 0) {
      std::fill(stamp.begin(), stamp.end(), 0);
      query = 1;
    }
  }
};

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Integer cell coordinate of x, clamped far inside int32 so that conversions never overflow.
inline int cell_of(double x, double origin, double inv_cell) {
  double t = std::floor((x - origin) * inv_cell);
  return static_cast<int>(std::clamp(t, -1.0e9, 1.0e9));
}

inline double axis_gap(double p, double lo, double hi) { return p < lo ? lo - p : (p > hi ? p - hi : 0.0); }

}  // namespace

bool triangle_box_overlap(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& center, const Vec3& half) {
  const Vec3 v[3] = {a - center, b - center, c - center};
  // The box's face normals: the triangle's bounding box against the box.
  for (int k = 0; k < 3; ++k) {
    double lo = std::min({v[0][k], v[1][k], v[2][k]}), hi = std::max({v[0][k], v[1][k], v[2][k]});
    if (lo > half[k] || hi < -half[k]) return false;
  }
  // The triangle's normal.
  const Vec3 e[3] = {v[1] - v[0], v[2] - v[1], v[0] - v[2]};
  const Vec3 n = cross(e[0], e[1]);
  {
    double r = half.x * std::fabs(n.x) + half.y * std::fabs(n.y) + half.z * std::fabs(n.z);
    double s = dot(n, v[0]);
    if (std::fabs(s) > r) return false;
  }
  // The nine cross products of edges and box axes.
  for (const Vec3& ed : e) {
    for (int k = 0; k < 3; ++k) {
      Vec3 axis;
      if (k == 0) axis = {0, -ed.z, ed.y};
      else if (k == 1) axis = {ed.z, 0, -ed.x};
      else axis = {-ed.y, ed.x, 0};
      double p0 = dot(axis, v[0]), p1 = dot(axis, v[1]), p2 = dot(axis, v[2]);
      double lo = std::min({p0, p1, p2}), hi = std::max({p0, p1, p2});
      double r = half.x * std::fabs(axis.x) + half.y * std::fabs(axis.y) + half.z * std::fabs(axis.z);
      if (lo > r || hi < -r) return false;
    }
  }
  return true;
}

double cell_size_for(const MeshTotals& t, double factor) {
  if (t.faces == 0) return 1.0;
  const double extent = std::max({t.box.size().x, t.box.size().y, t.box.size().z});
  const double n = static_cast<double>(t.faces);
  double c = factor * t.edges / (3.0 * n);
  c = std::max({c, extent / 1048576.0, 1e-300});
  if (!(c > 0) || !std::isfinite(c)) c = 1.0;
  // A mesh with a few huge triangles among small ones would make those touch millions of
  // cells: grow the cell until the estimated references stay within 16 per triangle.
  for (int iter = 0; iter < 200 && 2 * t.area / (c * c) + t.edges / c + n > 16.0 * n; ++iter) c *= 1.25;
  return c;
}

double choose_cell_size(const std::vector<StoredTriangle>& tris, double factor) {
  MeshTotals t;
  for (const auto& x : tris) t.add(x.v);
  return cell_size_for(t, factor);
}

FaceGrid::FaceGrid(const std::vector<StoredTriangle>& triangles, Vec3 origin, double cell, const Box3& region)
    : origin_(origin), cell_(cell), inv_cell_(1.0 / cell), impl_(std::make_unique<Impl>()) {
  scale_ = std::max({std::fabs(origin.x), std::fabs(origin.y), std::fabs(origin.z)}) + cell;
  tris_.reserve(triangles.size());
  ids_.reserve(triangles.size());
  for (const auto& t : triangles) {
    tris_.push_back(prepare_triangle(t.v[0], t.v[1], t.v[2]));
    ids_.push_back(t.face);
    for (const auto& v : t.v) scale_ = std::max({scale_, std::fabs(v.x), std::fabs(v.y), std::fabs(v.z)});
  }
  // Cell range of the region (cells whose box lies in the region's cell range).
  int rlo[3] = {std::numeric_limits<int>::min(), std::numeric_limits<int>::min(), std::numeric_limits<int>::min()};
  int rhi[3] = {std::numeric_limits<int>::max(), std::numeric_limits<int>::max(), std::numeric_limits<int>::max()};
  if (!region.empty()) {
    for (int k = 0; k < 3; ++k) {
      rlo[k] = static_cast<int>(std::llround((region.lo[k] - origin_[k]) * inv_cell_));
      rhi[k] = static_cast<int>(std::llround((region.hi[k] - origin_[k]) * inv_cell_)) - 1;
    }
  }
  struct Ref {
    int x, y, z;
    std::uint32_t local;
    bool operator<(const Ref& o) const {
      if (z != o.z) return z < o.z;
      if (y != o.y) return y < o.y;
      if (x != o.x) return x < o.x;
      return local < o.local;
    }
  };
  std::vector<Ref> refs;
  refs.reserve(tris_.size() * 4);
  const double eps = 1e-9 * cell_;  // closed cells, a little larger: a face on a cell's border is in both
  const Vec3 half{0.5 * cell_ + eps, 0.5 * cell_ + eps, 0.5 * cell_ + eps};
  for (std::uint32_t i = 0; i < tris_.size(); ++i) {
    const GridTriangle& t = tris_[i];
    int lo[3], hi[3];
    for (int k = 0; k < 3; ++k) {
      double mn = std::min({t.a[k], t.b[k], t.c[k]}) - eps, mx = std::max({t.a[k], t.b[k], t.c[k]}) + eps;
      lo[k] = std::max(cell_of(mn, origin_[k], inv_cell_), rlo[k]);
      hi[k] = std::min(cell_of(mx, origin_[k], inv_cell_), rhi[k]);
    }
    const bool single = lo[0] == hi[0] && lo[1] == hi[1] && lo[2] == hi[2];
    for (int z = lo[2]; z <= hi[2]; ++z)
      for (int y = lo[1]; y <= hi[1]; ++y)
        for (int x = lo[0]; x <= hi[0]; ++x) {
          if (!single) {
            Vec3 ctr{origin_.x + (x + 0.5) * cell_, origin_.y + (y + 0.5) * cell_, origin_.z + (z + 0.5) * cell_};
            if (!triangle_box_overlap(t.a, t.b, t.c, ctr, half)) continue;
          }
          refs.push_back({x, y, z, i});
        }
  }
  std::sort(refs.begin(), refs.end());
  refs_.reserve(refs.size());
  openvdb::tree::ValueAccessor<CellTree, false> acc(impl_->tree);
  for (std::size_t i = 0; i < refs.size();) {
    std::size_t j = i;
    while (j < refs.size() && refs[j].x == refs[i].x && refs[j].y == refs[i].y && refs[j].z == refs[i].z) ++j;
    acc.setValueOn(openvdb::Coord(refs[i].x, refs[i].y, refs[i].z), static_cast<std::uint32_t>(cell_begin_.size()));
    cell_begin_.push_back(static_cast<std::uint32_t>(refs_.size()));
    for (std::size_t k = i; k < j; ++k) refs_.push_back(refs[k].local);
    i = j;
  }
  cell_begin_.push_back(static_cast<std::uint32_t>(refs_.size()));
}

FaceGrid::~FaceGrid() = default;

FaceGrid::ScratchPtr FaceGrid::make_scratch() const { return ScratchPtr(new Scratch(*this)); }
void FaceGrid::ScratchDeleter::operator()(Scratch* s) const { delete s; }

std::size_t FaceGrid::memory_bytes() const {
  return tris_.capacity() * sizeof(GridTriangle) + ids_.capacity() * 4 + refs_.capacity() * 4 +
         cell_begin_.capacity() * 4 + impl_->tree.memUsage();
}

void FaceGrid::nearest(const Vec3& p, std::uint32_t hint, NearestHit& best, Scratch& s, std::uint64_t& tested) const {
  s.begin();
  const std::uint32_t q = s.query;
  // Lower bounds (cell and box distances) prune only when they exceed the best by more
  // than their rounding at the scale of the coordinates: a face as near as the best is
  // always tested, so ties are settled by face id whatever the order of the visit.
  const double tol = 64 * std::numeric_limits<double>::epsilon() * (std::max({std::fabs(p.x), std::fabs(p.y), std::fabs(p.z)}) + scale_);
  auto beyond = [&](double bound2) { return bound2 > best.d2 + tol * (2 * std::sqrt(best.d2) + tol); };
  auto visit_cell = [&](std::uint32_t cell) {
    for (std::uint32_t k = cell_begin_[cell], e = cell_begin_[cell + 1]; k < e; ++k) {
      const std::uint32_t t = refs_[k];
      if (s.stamp[t] == q) continue;
      s.stamp[t] = q;
      if (beyond(box_lower_bound2(p, tris_[t]))) continue;
      test(p, t, best);
      ++tested;
    }
  };
  if (hint < tris_.size()) {
    s.stamp[hint] = q;
    test(p, hint, best);
    ++tested;
  }

  // Fast path: the ball of the best hit spans at most 4 x 4 x 4 cells.
  if (best.found()) {
    const double r = std::sqrt(best.d2);
    int lo[3], hi[3];
    double n = 1;
    for (int k = 0; k < 3; ++k) {
      lo[k] = cell_of(p[k] - r, origin_[k], inv_cell_);
      hi[k] = cell_of(p[k] + r, origin_[k], inv_cell_);
      n *= static_cast<double>(hi[k] - lo[k] + 1);
    }
    if (n <= 64) {
      std::uint32_t cell;
      for (int z = lo[2]; z <= hi[2]; ++z) {
        const double gz = axis_gap(p.z, origin_.z + z * cell_, origin_.z + (z + 1) * cell_);
        for (int y = lo[1]; y <= hi[1]; ++y) {
          const double gy = axis_gap(p.y, origin_.y + y * cell_, origin_.y + (y + 1) * cell_);
          for (int x = lo[0]; x <= hi[0]; ++x) {
            const double gx = axis_gap(p.x, origin_.x + x * cell_, origin_.x + (x + 1) * cell_);
            if (beyond(gx * gx + gy * gy + gz * gz)) continue;
            if (s.acc.probeValue(openvdb::Coord(x, y, z), cell)) visit_cell(cell);
          }
        }
      }
      return;
    }
  }

  auto box_d2 = [&](const openvdb::Coord& o, int dim) {
    double d2 = 0;
    for (int k = 0; k < 3; ++k) {
      double g = axis_gap(p[k], origin_[k] + o[k] * cell_, origin_[k] + (o[k] + dim) * cell_);
      d2 += g * g;
    }
    return d2;
  };
  auto& cells = s.cells;
  auto visit_leaf = [&](const LeafT* leaf) {
    cells.clear();
    for (auto it = leaf->cbeginValueOn(); it; ++it) {
      const double d2 = box_d2(it.getCoord(), 1);
      if (!beyond(d2)) cells.push_back({d2, *it});
    }
    std::sort(cells.begin(), cells.end());
    for (const auto& [d2, cell] : cells) {
      if (beyond(d2)) break;
      visit_cell(cell);
    }
  };

  // A bounded ball of moderate size: the leaves (8^3 cells) it overlaps, nearest first.
  if (best.found()) {
    const double r = std::sqrt(best.d2);
    int lo[3], hi[3];
    double n = 1;
    for (int k = 0; k < 3; ++k) {
      lo[k] = cell_of(p[k] - r, origin_[k], inv_cell_) & ~(LeafT::DIM - 1);
      hi[k] = cell_of(p[k] + r, origin_[k], inv_cell_);
      n *= static_cast<double>((hi[k] - lo[k]) / LeafT::DIM + 1);
    }
    if (n <= 512) {
      auto& leaves = s.leaves;
      leaves.clear();
      for (int z = lo[2]; z <= hi[2]; z += LeafT::DIM)
        for (int y = lo[1]; y <= hi[1]; y += LeafT::DIM)
          for (int x = lo[0]; x <= hi[0]; x += LeafT::DIM) {
            const openvdb::Coord o(x, y, z);
            const double d2 = box_d2(o, LeafT::DIM);
            if (beyond(d2)) continue;
            if (const LeafT* leaf = s.acc.probeConstLeaf(o)) leaves.push_back({d2, leaf});
          }
      std::sort(leaves.begin(), leaves.end(), [](const auto& u, const auto& v) { return u.first < v.first; });
      for (const auto& [d2, leaf] : leaves) {
        if (beyond(d2)) break;
        visit_leaf(static_cast<const LeafT*>(leaf));
      }
      return;
    }
  }

  // Best-first over the tree: nodes and cells in order of distance, pruned by the best.
  using Entry = Scratch::Entry;
  auto& heap = s.heap;
  heap.clear();
  auto push = [&](double d2, int level, const void* node, std::uint32_t cell) {
    if (beyond(d2)) return;
    heap.push_back({d2, level, node, cell});
    std::push_heap(heap.begin(), heap.end(), std::greater<Entry>());
  };
  const RootT& root = impl_->tree.root();
  // A first bound, cheaply: descend greedily to the nearest leaf and visit it. The
  // best-first search below then prunes nearly everything it would otherwise push.
  {
    const Internal5* n5 = nullptr;
    double b5 = kInf;
    for (auto it = root.cbeginChildOn(); it; ++it) {
      const double d2 = box_d2(it->origin(), Internal5::DIM);
      if (d2 < b5) b5 = d2, n5 = &*it;
    }
    const Internal4* n4 = nullptr;
    double b4 = kInf;
    if (n5)
      for (auto it = n5->cbeginChildOn(); it; ++it) {
        const double d2 = box_d2(it->origin(), Internal4::DIM);
        if (d2 < b4) b4 = d2, n4 = &*it;
      }
    const LeafT* nl = nullptr;
    double bl = kInf;
    if (n4)
      for (auto it = n4->cbeginChildOn(); it; ++it) {
        const double d2 = box_d2(it->origin(), LeafT::DIM);
        if (d2 < bl) bl = d2, nl = &*it;
      }
    if (nl && !beyond(bl)) visit_leaf(nl);
  }
  for (auto it = root.cbeginChildOn(); it; ++it) push(box_d2(it->origin(), Internal5::DIM), 3, &*it, 0);
  while (!heap.empty()) {
    std::pop_heap(heap.begin(), heap.end(), std::greater<Entry>());
    Entry e = heap.back();
    heap.pop_back();
    if (beyond(e.d2)) break;
    switch (e.level) {
      case 3: {
        const auto* n = static_cast<const Internal5*>(e.node);
        for (auto it = n->cbeginChildOn(); it; ++it) push(box_d2(it->origin(), Internal4::DIM), 2, &*it, 0);
        break;
      }
      case 2: {
        const auto* n = static_cast<const Internal4*>(e.node);
        for (auto it = n->cbeginChildOn(); it; ++it) push(box_d2(it->origin(), LeafT::DIM), 1, &*it, 0);
        break;
      }
      case 1:
        // A leaf's cells are visited here, nearest first, rather than pushed one by one.
        visit_leaf(static_cast<const LeafT*>(e.node));
        break;
      default: visit_cell(e.cell);
    }
  }
}

void FaceGrid::within(const Vec3& c, double r2, std::vector<RangeHit>& out, Scratch& s, std::uint64_t& tested) const {
  s.begin();
  const std::uint32_t q = s.query;
  const double tol = 64 * std::numeric_limits<double>::epsilon() * (std::max({std::fabs(c.x), std::fabs(c.y), std::fabs(c.z)}) + scale_);
  auto visit_cell = [&](std::uint32_t cell) {
    for (std::uint32_t k = cell_begin_[cell], e = cell_begin_[cell + 1]; k < e; ++k) {
      const std::uint32_t t = refs_[k];
      if (s.stamp[t] == q) continue;
      s.stamp[t] = q;
      const GridTriangle& g = tris_[t];
      if (box_lower_bound2(c, g) > r2 + tol * (2 * std::sqrt(r2) + tol)) continue;
      const ClosestPoint cp = closest_point(c, g);
      ++tested;
      if (cp.distance2 <= r2) out.push_back({cp.distance2, t, cp.point});
    }
  };
  const double r = std::sqrt(r2);
  int lo[3], hi[3];
  double n = 1;
  for (int k = 0; k < 3; ++k) {
    lo[k] = cell_of(c[k] - r, origin_[k], inv_cell_);
    hi[k] = cell_of(c[k] + r, origin_[k], inv_cell_);
    n *= static_cast<double>(hi[k] - lo[k] + 1);
  }
  auto box_d2 = [&](const openvdb::Coord& o, int dim) {
    double d2 = 0;
    for (int k = 0; k < 3; ++k) {
      double g = axis_gap(c[k], origin_[k] + o[k] * cell_, origin_[k] + (o[k] + dim) * cell_);
      d2 += g * g;
    }
    return d2;
  };
  if (n <= 512) {
    std::uint32_t cell;
    for (int z = lo[2]; z <= hi[2]; ++z)
      for (int y = lo[1]; y <= hi[1]; ++y)
        for (int x = lo[0]; x <= hi[0]; ++x) {
          openvdb::Coord ijk(x, y, z);
          if (box_d2(ijk, 1) > r2) continue;
          if (s.acc.probeValue(ijk, cell)) visit_cell(cell);
        }
    return;
  }
  // A larger ball: the leaves it overlaps, if not too many.
  double leaves = 1;
  for (int k = 0; k < 3; ++k) {
    lo[k] &= ~(LeafT::DIM - 1);
    leaves *= static_cast<double>((hi[k] - lo[k]) / LeafT::DIM + 1);
  }
  if (leaves <= 4096) {
    for (int z = lo[2]; z <= hi[2]; z += LeafT::DIM)
      for (int y = lo[1]; y <= hi[1]; y += LeafT::DIM)
        for (int x = lo[0]; x <= hi[0]; x += LeafT::DIM) {
          const openvdb::Coord o(x, y, z);
          if (box_d2(o, LeafT::DIM) > r2) continue;
          if (const LeafT* leaf = s.acc.probeConstLeaf(o))
            for (auto v = leaf->cbeginValueOn(); v; ++v)
              if (box_d2(v.getCoord(), 1) <= r2) visit_cell(*v);
        }
    return;
  }
  // A large ball: walk the tree, entering only nodes that reach into it.
  const RootT& root = impl_->tree.root();
  for (auto i5 = root.cbeginChildOn(); i5; ++i5) {
    if (box_d2(i5->origin(), Internal5::DIM) > r2) continue;
    for (auto i4 = i5->cbeginChildOn(); i4; ++i4) {
      if (box_d2(i4->origin(), Internal4::DIM) > r2) continue;
      for (auto lf = i4->cbeginChildOn(); lf; ++lf) {
        if (box_d2(lf->origin(), LeafT::DIM) > r2) continue;
        for (auto v = lf->cbeginValueOn(); v; ++v)
          if (box_d2(v.getCoord(), 1) <= r2) visit_cell(*v);
      }
    }
  }
}

Vec3 FaceGrid::pseudo_normal(const NearestHit& hit, Scratch& s) const {
  return pseudo_normal(tris_[hit.local], hit.feature, hit.point, s);
}

Vec3 FaceGrid::pseudo_normal(const GridTriangle& t, Feature feature, const Vec3& point, Scratch& s) const {
  auto unit_normal = [](const GridTriangle& g) {
    Vec3 n = cross(g.b - g.a, g.c - g.a);
    double l = norm(n);
    return l > 0 ? n / l : Vec3{};
  };
  if (feature == Feature::face) return unit_normal(t);
  const Vec3 corner[3] = {t.a, t.b, t.c};
  int va = -1, vb = -1;  // the feature's corners
  switch (feature) {
    case Feature::vertex0: va = 0; break;
    case Feature::vertex1: va = 1; break;
    case Feature::vertex2: va = 2; break;
    case Feature::edge01: va = 0, vb = 1; break;
    case Feature::edge12: va = 1, vb = 2; break;
    case Feature::edge20: va = 2, vb = 0; break;
    default: break;
  }
  std::uint32_t cell;
  openvdb::Coord ijk(cell_of(point.x, origin_.x, inv_cell_), cell_of(point.y, origin_.y, inv_cell_),
                     cell_of(point.z, origin_.z, inv_cell_));
  Vec3 sum;
  bool any = false;
  // The point may sit on a cell border: look in the neighbours it touches too.
  s.begin();
  const std::uint32_t q = s.query;
  for (int dz = -1; dz <= 1; ++dz)
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        openvdb::Coord c = ijk.offsetBy(dx, dy, dz);
        bool touches = true;
        for (int k = 0; k < 3; ++k) {
          double lo = origin_[k] + c[k] * cell_, hi = lo + cell_;
          if (point[k] < lo - 1e-9 * cell_ || point[k] > hi + 1e-9 * cell_) touches = false;
        }
        if (!touches || !s.acc.probeValue(c, cell)) continue;
        for (std::uint32_t k = cell_begin_[cell], e = cell_begin_[cell + 1]; k < e; ++k) {
          const std::uint32_t f = refs_[k];
          if (s.stamp[f] == q) continue;
          s.stamp[f] = q;
          const GridTriangle& g = tris_[f];
          const Vec3 gc[3] = {g.a, g.b, g.c};
          int ia = -1, ib = -1;
          for (int m = 0; m < 3; ++m) {
            if (gc[m] == corner[va]) ia = m;
            if (vb >= 0 && gc[m] == corner[vb]) ib = m;
          }
          if (ia < 0 || (vb >= 0 && ib < 0)) continue;
          const Vec3 n = unit_normal(g);
          if (vb >= 0) {
            sum += n;
          } else {
            const Vec3 e1 = gc[(ia + 1) % 3] - gc[ia], e2 = gc[(ia + 2) % 3] - gc[ia];
            const double l1 = norm(e1), l2 = norm(e2);
            if (l1 > 0 && l2 > 0) sum += n * std::acos(std::clamp(dot(e1, e2) / (l1 * l2), -1.0, 1.0));
          }
          any = true;
        }
      }
  return any ? sum : unit_normal(t);
}

}  // namespace metro
