#pragma once
// FaceGrid: the non-pivot mesh's spatial index, the paper's uniform grid made sparse.
//
// Space is cut into cubic cells of size `cell` (model units) from a global `origin`;
// only cells that a triangle touches exist, as active voxels of an OpenVDB tree
// (Tree4<uint32, 5, 4, 3>: 8^3 leaves, 128^3 and 4096^3 internal nodes). A voxel's value
// indexes a cell whose faces (those whose triangle, not just its bounding box, overlaps
// the cell: Akenine-Moller's separating-axis test) are a range of one contiguous array.
//
// nearest(): the point's nearest triangle. The caller's best hit so far (typically the
// previous sample's face, since neighbouring samples share their answer) bounds the search
// ball; when the ball spans a few cells they are read directly, otherwise the tree is
// searched best-first from the root, nodes in order of distance, which crosses empty space
// a whole 128^3 or 8^3 block at a time. Either way a cell is visited only if it is nearer
// than the best face so far and the search stops when the next cell is farther (the
// paper's rule). Distances are exact (point_triangle.h); ties go to the lowest face id, so
// the answer does not depend on the hint or the visiting order.
//
// A grid may be restricted to a region (a brick of an out-of-core index): it then holds
// only the cells inside the region, with every face touching them.
//
// Thread-safety: const methods are safe from many threads, each with its own Scratch.

#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <type_traits>
#include <utility>
#include <vector>

#include "metro/ingest/ingest.h"
#include "metro/index/point_triangle.h"
#include "metro/core/vec.h"

namespace metro {

using GridTriangle = PreparedTriangle;

// An allocator whose default construction leaves the memory as it is: arrays of
// trivially copyable elements that a build writes in full anyway are not first zeroed
// (a brick's 150 bytes a face, rebuilt at every load of the brick).
template <class T>
struct UninitAllocator : std::allocator<T> {
  template <class U>
  struct rebind {
    using other = UninitAllocator<U>;
  };
  UninitAllocator() noexcept = default;
  template <class U>
  UninitAllocator(const UninitAllocator<U>&) noexcept {}
  template <class U>
  void construct(U*) noexcept {
    static_assert(std::is_trivially_copyable<U>::value, "left uninitialised");
  }
  template <class U, class... A>
  void construct(U* p, A&&... a) {
    ::new (static_cast<void*>(p)) U(std::forward<A>(a)...);
  }
};
template <class T>
using UninitVector = std::vector<T, UninitAllocator<T>>;

struct NearestHit {
  std::uint32_t part = 0;  // which grid of an index (a brick), 0 in memory
  std::uint32_t local = std::numeric_limits<std::uint32_t>::max();  // index in the grid
  std::uint32_t face = std::numeric_limits<std::uint32_t>::max();   // face id of the mesh
  double d2 = std::numeric_limits<double>::infinity();
  Vec3 point;
  Feature feature = Feature::face;
  bool found() const { return d2 < std::numeric_limits<double>::infinity(); }
  // Strictly better: nearer, or as near with a lower face id.
  bool better_than(double od2, std::uint32_t oface) const { return d2 < od2 || (d2 == od2 && face < oface); }
};

class FaceGrid {
public:
  // `origin` and `cell` define the global lattice (shared by all bricks of an index);
  // `region`, if not empty, restricts the cells kept (cell boxes of the lattice).
  FaceGrid(const std::vector<StoredTriangle>& triangles, Vec3 origin, double cell, const Box3& region = Box3());
  // The same from `n` triangles that `source` gives a block at a time (from several
  // threads at once): a store is indexed without a copy of the whole of it.
  using TriangleSource = std::function<void(std::size_t first, std::size_t count, std::vector<StoredTriangle>& out)>;
  // A grid's arrays, kept to build the next grid in: memory a process touched before is
  // not zeroed again by the kernel (a brick index loads bricks again and again; on a
  // virtual machine the first touch of a page costs more than the build's own work).
  struct Storage {
    UninitVector<GridTriangle> tris;
    UninitVector<std::uint32_t> ids, refs, cell_begin;
    std::size_t bytes() const {
      return tris.capacity() * sizeof(GridTriangle) + (ids.capacity() + refs.capacity() + cell_begin.capacity()) * 4;
    }
  };
  FaceGrid(std::size_t n, const TriangleSource& source, Vec3 origin, double cell, const Box3& region = Box3(),
           Storage reuse = Storage());
  // The arrays, for another grid (this one is then empty).
  Storage take_storage();
  ~FaceGrid();
  FaceGrid(const FaceGrid&) = delete;
  FaceGrid& operator=(const FaceGrid&) = delete;

  class Scratch;  // per-thread query state (an OpenVDB accessor, visit stamps)
  struct ScratchDeleter {
    void operator()(Scratch* s) const;
  };
  using ScratchPtr = std::unique_ptr<Scratch, ScratchDeleter>;
  ScratchPtr make_scratch() const;

  // Improves `best` with this grid's triangles. If `hint` is a valid local index, that
  // triangle is tested first. Counts exact distance evaluations into `tested`.
  void nearest(const Vec3& p, std::uint32_t hint, NearestHit& best, Scratch& scratch, std::uint64_t& tested) const;

  // Every triangle within distance sqrt(r2) of `c` (exact distances), appended to `out`
  // with its squared distance. Counts the exact distances into `tested`.
  struct RangeHit {
    double d2;
    std::uint32_t local;
    Vec3 point;  // the triangle's closest point to c
  };
  void within(const Vec3& c, double r2, std::vector<RangeHit>& out, Scratch& scratch, std::uint64_t& tested) const;

  // Every triangle touching a cell that overlaps `box`, each once, appended to `out` as
  // local indices: false (and nothing appended) if the box spans more than `max_cells`
  // cells. A triangle with a point in the box is among them (its cell holds it).
  bool gather(const Box3& box, double max_cells, std::vector<std::uint32_t>& out, Scratch& scratch) const;

  // The angle-weighted pseudo-normal (Baerentzen & Aanaes 2005) of the mesh at a hit of
  // this grid: the face normal inside a face; on an edge the sum of the unit normals of the
  // faces sharing it, at a vertex their sum weighted by the faces' angles there. Faces are
  // matched by exact corner coordinates among those of the cell holding the hit point
  // (every face through a point touches the point's cell). Not normalised.
  Vec3 pseudo_normal(const NearestHit& hit, Scratch& scratch) const;
  // The same for a hit on `t` (a triangle of this grid or of a neighbouring brick) whose
  // point lies in one of this grid's cells.
  Vec3 pseudo_normal(const GridTriangle& t, Feature feature, const Vec3& point, Scratch& scratch) const;
  // Whether a hit lies on a boundary edge of the mesh (--ignore-boundary): on an edge that
  // no other face holds, or at a vertex that is an end of such an edge (faces matched by
  // exact corner coordinates, as above). Never inside a face.
  bool on_boundary(const NearestHit& hit, Scratch& scratch) const;
  bool on_boundary(const GridTriangle& t, Feature feature, const Vec3& point, Scratch& scratch) const;

  std::size_t triangles() const { return tris_.size(); }
  std::size_t capacity() const { return tris_.capacity(); }  // the triangles its arrays hold
  const GridTriangle& triangle(std::uint32_t local) const { return tris_[local]; }
  std::uint32_t face_id(std::uint32_t local) const { return ids_[local]; }
  std::size_t cells() const { return cell_begin_.empty() ? 0 : cell_begin_.size() - 1; }
  std::size_t references() const { return refs_.size(); }
  double cell_size() const { return cell_; }
  double scale() const { return scale_; }  // the largest coordinate magnitude
  std::size_t memory_bytes() const;

  // Tests `p` against one triangle and updates `best`.
  void test(const Vec3& p, std::uint32_t local, NearestHit& best) const {
    const GridTriangle& t = tris_[local];
    ClosestPoint cp = closest_point(p, t);
    if (cp.distance2 < best.d2 || (cp.distance2 == best.d2 && ids_[local] < best.face)) {
      best.d2 = cp.distance2;
      best.local = local;
      best.face = ids_[local];
      best.point = cp.point;
      best.feature = cp.feature;
    }
  }

private:
  struct Impl;
  struct NearestSearch;  // nearest()'s state and its three ways of visiting the cells
  // Calls f(t) for each triangle t of `cell` not yet seen by the scratch's current query.
  template <class F>
  void for_new_faces(std::uint32_t cell, Scratch& s, F&& f) const;
  // Calls f(triangle) once for each triangle of the cells that `point` touches.
  template <class F>
  void for_faces_at(const Vec3& point, Scratch& s, F&& f) const;
  UninitVector<GridTriangle> tris_;
  UninitVector<std::uint32_t> ids_;
  UninitVector<std::uint32_t> refs_;        // local triangle indices, cell by cell
  UninitVector<std::uint32_t> cell_begin_;  // cell k's faces: refs_[begin[k], begin[k+1])
  Vec3 origin_;
  double scale_ = 0;  // largest coordinate magnitude: the scale of rounding errors
  double cell_;
  double inv_cell_;
  std::unique_ptr<Impl> impl_;
};

// What the cell size rule needs of a mesh, accumulated triangle by triangle (in store
// order, so that an index built in memory and one built brick by brick agree).
struct MeshTotals {
  std::uint64_t faces = 0;
  double edges = 0;  // sum of the triangles' perimeters
  double area = 0;
  Box3 box;
  void add(const Triangle& t) {
    ++faces;
    edges += norm(t[1] - t[0]) + norm(t[2] - t[1]) + norm(t[0] - t[2]);
    area += 0.5 * norm(cross(t[1] - t[0], t[2] - t[0]));
    for (const auto& v : t) box.add(v);
  }
};

// The cell size rule (docs/algorithms.md): `factor` x the mean edge length, enlarged if
// needed so that the triangles touch at most 16 cells each on average (estimated as
// 2 area / c^2 + perimeter / c + 1 a triangle), and never more than 2^20 cells an axis.
double cell_size_for(const MeshTotals& totals, double factor);
double choose_cell_size(const std::vector<StoredTriangle>& triangles, double factor = 1.0);

// Triangle / axis-aligned box overlap (Akenine-Moller 2001), closed sets.
bool triangle_box_overlap(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& box_center, const Vec3& half);

// The same test of one triangle against many boxes of one size (the cells of a lattice),
// with everything that does not depend on the box done once: the 13 separating axes (the
// box's 3, the triangle's normal, the 9 edge x box-axis products), the triangle's extent
// along each and the box's radius. A box then costs a dot product and two comparisons an
// axis; a box holding a corner of the triangle overlaps it without them.
class CellOverlap {
public:
  CellOverlap(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& half);
  bool operator()(const Vec3& box_center) const;

private:
  bool inside(const Vec3& v, const Vec3& center) const {
    return std::fabs(v.x - center.x) <= half_.x && std::fabs(v.y - center.y) <= half_.y &&
           std::fabs(v.z - center.z) <= half_.z;
  }
  Vec3 a_, b_, c_, half_;
  Vec3 lo_box_, hi_box_;
  Vec3 axis_[10];
  double lo_[10], hi_[10], r_[10];
};

}  // namespace metro
