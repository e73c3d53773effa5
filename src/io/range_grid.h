#pragma once
// A range image as the PLY reader gathers it (a range_grid element: docs/formats.md, "Range
// grids"), and its triangulation. Private to the io stage.

#include <cstddef>
#include <cstdint>
#include <vector>

#include "metro/core/vec.h"

namespace metro::detail {

class RangeGrid {
public:
  // A grid of cols x rows cells; `max_edge`: --grid-max-edge (0 keeps every triangle).
  RangeGrid(std::uint64_t cols, std::uint64_t rows, double max_edge) : cols_(cols), rows_(rows), max_edge_(max_edge) {}

  // Filled by the reader: every vertex of the file (24 bytes each), then each cell's
  // vertex or -1 (8 bytes a cell), row by row.
  std::vector<Vec3>& points() { return points_; }
  std::vector<std::int64_t>& cells() { return cells_; }

  // Once the cells are read: the edge limit, from the median grid edge.
  void start();
  // The next cells' triangles appended to `faces`, until `faces` holds `limit` or every
  // cell is done; true when every cell is.
  bool emit(std::vector<Face>& faces, std::size_t limit);

private:
  double dist2(std::int64_t a, std::int64_t b) const;
  void emit_cell(std::vector<Face>& faces, std::int64_t a, std::int64_t b, std::int64_t d, std::int64_t e) const;

  std::uint64_t cols_, rows_;
  double max_edge_;
  std::vector<Vec3> points_;
  std::vector<std::int64_t> cells_;
  double limit2_ = 0;  // the longest edge a triangle may have, squared
  std::uint64_t next_ = 0;  // the cell to triangulate next
};

}  // namespace metro::detail
