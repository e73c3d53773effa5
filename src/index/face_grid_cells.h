#pragma once
// A FaceGrid's build, before its tree (face_grid.cpp): the triangles cut into the cells of
// a lattice, block by block, and the references sorted by cell. Free of OpenVDB, which
// only face_grid.cpp includes. Private to the index stage.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

#include "metro/index/face_grid.h"

namespace metro::detail {

// Integer cell coordinate of x, clamped far inside int32 so that conversions never overflow.
inline int cell_of(double x, double origin, double inv_cell) {
  double t = std::floor((x - origin) * inv_cell);
  return static_cast<int>(std::clamp(t, -1.0e9, 1.0e9));
}

// The arrays of a build, with room for `n`: recycled ones kept if they hold it, else new
// ones, for a brick (`spare`) with an eighth to spare (a brick's faces vary by a few per
// cent around its target), so that most loads fit the arrays they get.
template <class T>
void make_room(UninitVector<T>& v, std::size_t n, bool spare) {
  v.clear();
  if (v.capacity() >= n) return;
  v = UninitVector<T>();
  v.reserve(spare ? n + n / 8 : n);
}

// The lattice a build cuts its triangles by: cells of `cell` from `origin`, kept within
// [lo, hi] on each axis (the region's cells), each grown by eps.
struct CellFrame {
  Vec3 origin;
  double cell, inv_cell, eps;
  Vec3 half;  // a grown cell's half side
  int lo[3], hi[3];
};

// One block's cell references: (x, y, z) and the triangle's local index per reference.
struct BlockRefs {
  std::vector<int> cells;
  std::vector<std::uint32_t> local;
  double scale = 0;  // the largest coordinate magnitude
  int lo[3] = {std::numeric_limits<int>::max(), std::numeric_limits<int>::max(), std::numeric_limits<int>::max()};
};

struct CellRef {
  std::uint64_t key;  // Morton code of the cell (coordinates from the lowest cell): the cells
                      // of an 8^3 leaf, and their faces, end up next to each other
  std::uint32_t local;
};

// Prepares the block's triangles (local indices from i0) into tris and ids, and cuts each
// into the cells it overlaps.
void cut_block(const std::vector<StoredTriangle>& triangles, std::size_t i0, const CellFrame& f, GridTriangle* tris,
               std::uint32_t* ids, BlockRefs& out);

// The blocks' references joined in block order and sorted by cell (Morton order of the
// cell from `glo`, the lowest cell), faces in increasing local index within a cell.
UninitVector<CellRef> sorted_refs(const std::vector<BlockRefs>& blocks, const int glo[3]);

}  // namespace metro::detail
