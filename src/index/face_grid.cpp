// The only translation unit that includes OpenVDB (its headers are slow to compile).

#include "metro/index/face_grid.h"
#include "metro/core/morton.h"
#include "metro/core/tolerances.h"
#include "index/face_grid_cells.h"

// Without delayed loading (which version.h turns on): a leaf's buffer then never reads a
// mapped file, code that is in libopenvdb. metro's grid is made in memory; a leaf's layout
// and memory are the same either way.
#include <openvdb/version.h>
#undef OPENVDB_USE_DELAYED_LOADING
#include <openvdb/tools/Count.h>
#include <openvdb/tree/InternalNode.h>
#include <openvdb/tree/LeafNode.h>
#include <openvdb/tree/RootNode.h>
#include <openvdb/tree/Tree.h>
#include <openvdb/tree/ValueAccessor.h>
#include <oneapi/tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <queue>
#include <stdexcept>

namespace metro {

// OpenVDB's Tree4<uint32, 5, 4, 3> without the Tree class around its root. openvdb::tree::Tree
// is polymorphic, and its virtual file interface (readTopology, writeBuffers, ...) would be
// instantiated with it and link libopenvdb, whose 57,000 symbol bindings cost every run of
// metro 47 ms at start (docs/performance.md). The nodes, the accessor and the node manager
// are templates in the headers; this is the little of Tree they ask for.
template <class Root>
class NodeTree {
public:
  using RootNodeType = Root;
  using ValueType = typename Root::ValueType;
  using BuildType = typename Root::BuildType;
  using LeafNodeType = typename Root::LeafNodeType;
  static const openvdb::Index DEPTH = Root::LEVEL + 1;

  explicit NodeTree(const ValueType& background) : root_(background) {}
  Root& root() { return root_; }
  const Root& root() const { return root_; }
  void clear() { root_.clear(); }
  // Tree::memUsage's figure (the brick cache counts it): the nodes' and the Tree object's.
  openvdb::Index64 memUsage() const {
    return openvdb::tools::memUsage(*this) - sizeof(*this) + sizeof(openvdb::tree::Tree<Root>);
  }
  // An accessor registers with its tree only when it is "safe"; metro's are not.
  template <class A>
  void attachAccessor(A&) const {}
  template <class A>
  void releaseAccessor(A&) const {}

private:
  Root root_;
};

using CellTree = NodeTree<openvdb::tree::Tree4<std::uint32_t, 5, 4, 3>::Type::RootNodeType>;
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
  std::vector<Vec3> ends;  // on_boundary's edge ends

  // Starts a query: a fresh stamp value (stamps are reset when the counter wraps).
  void begin() {
    if (++query == 0) {
      std::fill(stamp.begin(), stamp.end(), 0);
      query = 1;
    }
  }
};

using detail::BlockRefs;
using detail::CellFrame;
using detail::CellRef;
using detail::cell_of;
using detail::cut_block;
using detail::make_room;
using detail::sorted_refs;

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

inline double axis_gap(double p, double lo, double hi) { return p < lo ? lo - p : (p > hi ? p - hi : 0.0); }

}  // namespace

FaceGrid::FaceGrid(const std::vector<StoredTriangle>& triangles, Vec3 origin, double cell, const Box3& region)
    : FaceGrid(
          triangles.size(),
          [&triangles](std::size_t first, std::size_t count, std::vector<StoredTriangle>& out) {
            out.assign(triangles.begin() + static_cast<std::ptrdiff_t>(first),
                       triangles.begin() + static_cast<std::ptrdiff_t>(first + count));
          },
          origin, cell, region) {}

FaceGrid::FaceGrid(std::size_t n, const TriangleSource& source, Vec3 origin, double cell, const Box3& region,
                   Storage reuse)
    : tris_(std::move(reuse.tris)),
      ids_(std::move(reuse.ids)),
      refs_(std::move(reuse.refs)),
      cell_begin_(std::move(reuse.cell_begin)),
      origin_(origin),
      cell_(cell),
      inv_cell_(1.0 / cell),
      impl_(std::make_unique<Impl>()) {
  const bool brick = !region.empty();
  make_room(tris_, n, brick);
  make_room(ids_, n, brick);
  cell_begin_.clear();
  tris_.resize(n);
  ids_.resize(n);
  CellFrame f;
  f.origin = origin_;
  f.cell = cell_;
  f.inv_cell = inv_cell_;
  f.eps = kCellSlack * cell_;  // closed cells, a little larger: a face on a cell's border is in both
  f.half = Vec3{0.5 * cell_ + f.eps, 0.5 * cell_ + f.eps, 0.5 * cell_ + f.eps};
  // The region's cell range (cells whose box lies in the region's cell range).
  const auto lattice = [&](double x, int k) { return static_cast<int>(std::llround((x - origin_[k]) * inv_cell_)); };
  for (int k = 0; k < 3; ++k) {
    f.lo[k] = brick ? lattice(region.lo[k], k) : std::numeric_limits<int>::min();
    f.hi[k] = brick ? lattice(region.hi[k], k) - 1 : std::numeric_limits<int>::max();
  }
  // Blocks of triangles, each prepared and cut into cell references on its own (in
  // parallel), then joined in block order: the same references in the same order for any
  // threads. Not isolated here: a caller that must not run other tasks meanwhile isolates
  // the build itself (a brick's, in the collaborative call that the threads wanting the
  // brick join: they take these blocks, which an isolation of its own would keep from them).
  constexpr std::size_t kBlock = 8192;
  std::vector<BlockRefs> blocks((n + kBlock - 1) / kBlock);
  tbb::parallel_for(std::size_t(0), blocks.size(), [&](std::size_t bi) {
    const std::size_t i0 = bi * kBlock;
    std::vector<StoredTriangle> triangles;
    source(i0, std::min(n, i0 + kBlock) - i0, triangles);
    cut_block(triangles, i0, f, tris_.data(), ids_.data(), blocks[bi]);
  });
  scale_ = std::max({std::fabs(origin.x), std::fabs(origin.y), std::fabs(origin.z)}) + cell;
  int glo[3] = {std::numeric_limits<int>::max(), std::numeric_limits<int>::max(), std::numeric_limits<int>::max()};
  for (const BlockRefs& b : blocks) {
    scale_ = std::max(scale_, b.scale);
    for (int k = 0; k < 3; ++k) glo[k] = std::min(glo[k], b.lo[k]);
  }
  const UninitVector<CellRef> refs = sorted_refs(blocks, glo);
  std::vector<BlockRefs>().swap(blocks);
  make_room(refs_, refs.size(), brick);
  // One voxel a cell, its value the cell's index; the cell's faces in refs_.
  openvdb::tree::ValueAccessor<CellTree, false> acc(impl_->tree);
  for (std::size_t i = 0; i < refs.size();) {
    const std::uint64_t key = refs[i].key;
    const openvdb::Coord ijk(glo[0] + static_cast<int>(morton_compact(key)), glo[1] + static_cast<int>(morton_compact(key >> 1)),
                             glo[2] + static_cast<int>(morton_compact(key >> 2)));
    acc.setValueOn(ijk, static_cast<std::uint32_t>(cell_begin_.size()));
    cell_begin_.push_back(static_cast<std::uint32_t>(refs_.size()));
    for (; i < refs.size() && refs[i].key == key; ++i) refs_.push_back(refs[i].local);
  }
  cell_begin_.push_back(static_cast<std::uint32_t>(refs_.size()));
}

FaceGrid::~FaceGrid() = default;

FaceGrid::Storage FaceGrid::take_storage() {
  Storage s;
  s.tris = std::move(tris_);
  s.ids = std::move(ids_);
  s.refs = std::move(refs_);
  s.cell_begin = std::move(cell_begin_);
  tris_.clear();
  ids_.clear();
  refs_.clear();
  cell_begin_.clear();
  impl_->tree.clear();
  return s;
}

FaceGrid::ScratchPtr FaceGrid::make_scratch() const { return ScratchPtr(new Scratch(*this)); }
void FaceGrid::ScratchDeleter::operator()(Scratch* s) const { delete s; }

std::size_t FaceGrid::memory_bytes() const {
  return tris_.capacity() * sizeof(GridTriangle) + ids_.capacity() * 4 + refs_.capacity() * 4 +
         cell_begin_.capacity() * 4 + impl_->tree.memUsage();
}

template <class F>
void FaceGrid::for_new_faces(std::uint32_t cell, Scratch& s, F&& f) const {
  const std::uint32_t q = s.query;
  for (std::uint32_t k = cell_begin_[cell], e = cell_begin_[cell + 1]; k < e; ++k) {
    const std::uint32_t t = refs_[k];
    if (s.stamp[t] == q) continue;
    s.stamp[t] = q;
    f(t);
  }
}

// nearest(): the point, the best so far and the pruning limit, and the three ways of
// visiting the cells, from the cheapest: a ball of at most 4 x 4 x 4 cells, the leaves of
// a ball of moderate size nearest first, else best-first over the tree.
struct FaceGrid::NearestSearch {
  const FaceGrid& g;
  const Vec3& p;
  NearestHit& best;
  Scratch& s;
  std::uint64_t& tested;
  // Lower bounds (cell and box distances) prune only when they exceed the best by more
  // than their rounding at the scale of the coordinates: a face as near as the best is
  // always tested, so ties are settled by face id whatever the order of the visit.
  const double tol = rounding_tolerance(p, g.scale_);
  // The pruning limit, refreshed whenever the best improves (not at every comparison).
  double limit = kInf;

  void refresh() { limit = best.found() ? best.d2 + tol * (2 * std::sqrt(best.d2) + tol) : kInf; }
  bool beyond(double bound2) const { return bound2 > limit; }
  void visit_cell(std::uint32_t cell) {
    g.for_new_faces(cell, s, [&](std::uint32_t t) {
      if (beyond(box_lower_bound2(p, g.tris_[t]))) return;
      const double before = best.d2;
      g.test(p, t, best);
      ++tested;
      if (best.d2 != before) refresh();
    });
  }
  double box_d2(const openvdb::Coord& o, int dim) const {
    double d2 = 0;
    for (int k = 0; k < 3; ++k) {
      double gap = axis_gap(p[k], g.origin_[k] + o[k] * g.cell_, g.origin_[k] + (o[k] + dim) * g.cell_);
      d2 += gap * gap;
    }
    return d2;
  }
  void visit_leaf(const LeafT* leaf) {
    auto& cells = s.cells;
    cells.clear();
    for (auto it = leaf->cbeginValueOn(); it; ++it) {
      const double d2 = box_d2(it.getCoord(), 1);
      if (!beyond(d2)) cells.push_back({d2, *it});
    }
    visit_nearest_first(cells);
  }
  // The cells (distance², cell) nearest first, while they may hold a face nearer than the
  // best.
  void visit_nearest_first(std::vector<std::pair<double, std::uint32_t>>& cells) {
    std::sort(cells.begin(), cells.end());
    for (const auto& [d2, cell] : cells) {
      if (beyond(d2)) break;
      visit_cell(cell);
    }
  }
  // The ball of the best hit, if it spans at most 4 x 4 x 4 cells: false, having done
  // nothing, if it spans more.
  bool small_ball() {
    const double r = std::sqrt(best.d2);
    int lo[3], hi[3];
    double n = 1;
    for (int k = 0; k < 3; ++k) {
      lo[k] = cell_of(p[k] - r, g.origin_[k], g.inv_cell_);
      hi[k] = cell_of(p[k] + r, g.origin_[k], g.inv_cell_);
      n *= static_cast<double>(hi[k] - lo[k] + 1);
    }
    if (!(n <= 64)) return false;
    // Nearest first: the cell of the point, which mostly holds the nearest face, then the
    // others while they may still hold a nearer one.
    auto& cells = s.cells;
    cells.clear();
    std::uint32_t cell;
    const Vec3& o = g.origin_;
    const double c = g.cell_;
    for (int z = lo[2]; z <= hi[2]; ++z) {
      const double gz = axis_gap(p.z, o.z + z * c, o.z + (z + 1) * c);
      for (int y = lo[1]; y <= hi[1]; ++y) {
        const double gy = axis_gap(p.y, o.y + y * c, o.y + (y + 1) * c);
        for (int x = lo[0]; x <= hi[0]; ++x) {
          const double gx = axis_gap(p.x, o.x + x * c, o.x + (x + 1) * c);
          const double d2 = gx * gx + gy * gy + gz * gz;
          if (beyond(d2)) continue;
          if (s.acc.probeValue(openvdb::Coord(x, y, z), cell)) cells.push_back({d2, cell});
        }
      }
    }
    visit_nearest_first(cells);
    return true;
  }
  // A bounded ball of moderate size: the leaves (8^3 cells) it overlaps, nearest first;
  // false, having done nothing, if they are more than 512.
  bool leaf_ball() {
    const double r = std::sqrt(best.d2);
    int lo[3], hi[3];
    double n = 1;
    for (int k = 0; k < 3; ++k) {
      lo[k] = cell_of(p[k] - r, g.origin_[k], g.inv_cell_) & ~(LeafT::DIM - 1);
      hi[k] = cell_of(p[k] + r, g.origin_[k], g.inv_cell_);
      n *= static_cast<double>((hi[k] - lo[k]) / LeafT::DIM + 1);
    }
    if (!(n <= 512)) return false;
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
    return true;
  }
  // A first bound, cheaply: descend greedily to the nearest leaf and visit it. The
  // best-first search then prunes nearly everything it would otherwise push.
  void greedy_leaf(const RootT& root) {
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
  // Best-first over the tree: nodes and cells in order of distance, pruned by the best.
  void best_first() {
    using Entry = Scratch::Entry;
    auto& heap = s.heap;
    heap.clear();
    auto push = [&](double d2, int level, const void* node, std::uint32_t cell) {
      if (beyond(d2)) return;
      heap.push_back({d2, level, node, cell});
      std::push_heap(heap.begin(), heap.end(), std::greater<Entry>());
    };
    const RootT& root = g.impl_->tree.root();
    greedy_leaf(root);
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
};

void FaceGrid::nearest(const Vec3& p, std::uint32_t hint, NearestHit& best, Scratch& s, std::uint64_t& tested) const {
  s.begin();
  NearestSearch search{*this, p, best, s, tested};
  search.refresh();
  if (hint < tris_.size()) {
    s.stamp[hint] = s.query;
    test(p, hint, best);
    ++tested;
    search.refresh();
  }
  if (best.found() && (search.small_ball() || search.leaf_ball())) return;
  search.best_first();
}

bool FaceGrid::gather(const Box3& box, double max_cells, std::vector<std::uint32_t>& out, Scratch& s) const {
  int lo[3], hi[3];
  double n = 1;
  for (int k = 0; k < 3; ++k) {
    lo[k] = cell_of(box.lo[k], origin_[k], inv_cell_);
    hi[k] = cell_of(box.hi[k], origin_[k], inv_cell_);
    n *= static_cast<double>(hi[k] - lo[k] + 1);
  }
  if (!(n <= max_cells)) return false;
  s.begin();
  std::uint32_t cell;
  for (int z = lo[2]; z <= hi[2]; ++z)
    for (int y = lo[1]; y <= hi[1]; ++y)
      for (int x = lo[0]; x <= hi[0]; ++x) {
        if (!s.acc.probeValue(openvdb::Coord(x, y, z), cell)) continue;
        for_new_faces(cell, s, [&](std::uint32_t t) { out.push_back(t); });
      }
  return true;
}

void FaceGrid::within(const Vec3& c, double r2, std::vector<RangeHit>& out, Scratch& s, std::uint64_t& tested) const {
  s.begin();
  const double tol = rounding_tolerance(c, scale_);
  const double limit = r2 + tol * (2 * std::sqrt(r2) + tol);
  auto visit_cell = [&](std::uint32_t cell) {
    for_new_faces(cell, s, [&](std::uint32_t t) {
      const GridTriangle& g = tris_[t];
      if (box_lower_bound2(c, g) > limit) return;
      const ClosestPoint cp = closest_point(c, g);
      ++tested;
      if (cp.distance2 <= r2) out.push_back({cp.distance2, t, cp.point});
    });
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

namespace {

// A hit's feature as corners of its triangle: (va, -1) for a vertex, (va, vb) for an edge.
std::pair<int, int> feature_corners(Feature feature) {
  switch (feature) {
    case Feature::vertex0: return {0, -1};
    case Feature::vertex1: return {1, -1};
    case Feature::vertex2: return {2, -1};
    case Feature::edge01: return {0, 1};
    case Feature::edge12: return {1, 2};
    case Feature::edge20: return {2, 0};
    default: return {-1, -1};
  }
}

Vec3 unit_normal(const GridTriangle& g) {
  Vec3 n = cross(g.b - g.a, g.c - g.a);
  double l = norm(n);
  return l > 0 ? n / l : Vec3{};
}

bool lexicographic_less(const Vec3& a, const Vec3& b) {
  return a.x < b.x || (a.x == b.x && (a.y < b.y || (a.y == b.y && a.z < b.z)));
}

}  // namespace

template <class F>
void FaceGrid::for_faces_at(const Vec3& point, Scratch& s, F&& f) const {
  std::uint32_t cell;
  openvdb::Coord ijk(cell_of(point.x, origin_.x, inv_cell_), cell_of(point.y, origin_.y, inv_cell_),
                     cell_of(point.z, origin_.z, inv_cell_));
  // The point may sit on a cell border: look in the neighbours it touches too.
  s.begin();
  for (int dz = -1; dz <= 1; ++dz)
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        openvdb::Coord c = ijk.offsetBy(dx, dy, dz);
        bool touches = true;
        for (int k = 0; k < 3; ++k) {
          double lo = origin_[k] + c[k] * cell_, hi = lo + cell_;
          if (point[k] < lo - kCellSlack * cell_ || point[k] > hi + kCellSlack * cell_) touches = false;
        }
        if (!touches || !s.acc.probeValue(c, cell)) continue;
        for_new_faces(cell, s, [&](std::uint32_t t) { f(tris_[t]); });
      }
}

Vec3 FaceGrid::pseudo_normal(const GridTriangle& t, Feature feature, const Vec3& point, Scratch& s) const {
  if (feature == Feature::face) return unit_normal(t);
  const Vec3 corner[3] = {t.a, t.b, t.c};
  const std::pair<int, int> corners = feature_corners(feature);
  const int va = corners.first, vb = corners.second;  // (not a structured binding: lambdas capture these)
  Vec3 sum;
  bool any = false;
  for_faces_at(point, s, [&](const GridTriangle& g) {
    const Vec3 gc[3] = {g.a, g.b, g.c};
    int ia = -1, ib = -1;
    for (int m = 0; m < 3; ++m) {
      if (gc[m] == corner[va]) ia = m;
      if (vb >= 0 && gc[m] == corner[vb]) ib = m;
    }
    if (ia < 0 || (vb >= 0 && ib < 0)) return;
    const Vec3 n = unit_normal(g);
    if (vb >= 0) {
      sum += n;
    } else {
      const Vec3 e1 = gc[(ia + 1) % 3] - gc[ia], e2 = gc[(ia + 2) % 3] - gc[ia];
      const double l1 = norm(e1), l2 = norm(e2);
      if (l1 > 0 && l2 > 0) sum += n * std::acos(std::clamp(dot(e1, e2) / (l1 * l2), -1.0, 1.0));
    }
    any = true;
  });
  return any ? sum : unit_normal(t);
}

bool FaceGrid::on_boundary(const NearestHit& hit, Scratch& s) const {
  return on_boundary(tris_[hit.local], hit.feature, hit.point, s);
}

bool FaceGrid::on_boundary(const GridTriangle& t, Feature feature, const Vec3& point, Scratch& s) const {
  if (feature == Feature::face) return false;
  const Vec3 corner[3] = {t.a, t.b, t.c};
  const std::pair<int, int> corners = feature_corners(feature);
  const int va = corners.first, vb = corners.second;  // (not a structured binding: lambdas capture these)
  // The far ends of the edges at corner va, once per face that holds the edge: an edge
  // that only one face holds is a boundary edge.
  std::vector<Vec3>& ends = s.ends;
  ends.clear();
  for_faces_at(point, s, [&](const GridTriangle& g) {
    const Vec3 gc[3] = {g.a, g.b, g.c};
    for (int m = 0; m < 3; ++m) {
      if (!(gc[m] == corner[va])) continue;
      for (int q : {(m + 1) % 3, (m + 2) % 3})
        if (vb < 0 || gc[q] == corner[vb]) ends.push_back(gc[q]);
      return;
    }
  });
  std::sort(ends.begin(), ends.end(), lexicographic_less);
  for (std::size_t i = 0; i < ends.size();) {
    std::size_t j = i + 1;
    while (j < ends.size() && ends[j] == ends[i]) ++j;
    if (j - i == 1) return true;
    i = j;
  }
  return false;
}

}  // namespace metro
