// A range image's triangulation (range_grid.h).

#include "io/range_grid.h"

#include <algorithm>
#include <limits>

namespace metro::detail {

// The squared longest edge a grid triangle may have: (F x the median grid edge)^2, the
// median over the edges between valid neighbours along the rows and the columns; +inf
// with F = 0 (every triangle kept).
void RangeGrid::start() {
  limit2_ = std::numeric_limits<double>::infinity();
  if (!(max_edge_ > 0)) return;
  std::vector<double> len2;
  for (std::uint64_t r = 0; r < rows_; ++r)
    for (std::uint64_t c = 0; c < cols_; ++c) {
      const std::int64_t a = cells_[r * cols_ + c];
      if (a < 0) continue;
      if (c + 1 < cols_ && cells_[r * cols_ + c + 1] >= 0) len2.push_back(dist2(a, cells_[r * cols_ + c + 1]));
      if (r + 1 < rows_ && cells_[(r + 1) * cols_ + c] >= 0) len2.push_back(dist2(a, cells_[(r + 1) * cols_ + c]));
    }
  if (len2.empty()) return;
  auto mid = len2.begin() + static_cast<std::ptrdiff_t>(len2.size() / 2);
  std::nth_element(len2.begin(), mid, len2.end());
  limit2_ = max_edge_ * max_edge_ * *mid;
}

bool RangeGrid::emit(std::vector<Face>& faces, std::size_t limit) {
  const std::int64_t* g = cells_.data();
  while (next_ < (rows_ - 1) * cols_ && faces.size() < limit) {
    const std::uint64_t r = next_ / cols_, c = next_ % cols_;
    ++next_;
    if (c + 1 == cols_) continue;
    emit_cell(faces, g[r * cols_ + c], g[r * cols_ + c + 1], g[(r + 1) * cols_ + c], g[(r + 1) * cols_ + c + 1]);
  }
  return next_ >= (rows_ - 1) * cols_;
}

double RangeGrid::dist2(std::int64_t a, std::int64_t b) const {
  const Vec3 d = points_[static_cast<std::size_t>(a)] - points_[static_cast<std::size_t>(b)];
  return dot(d, d);
}

// A cell of corners a (row r, column c), b (r, c + 1), d (r + 1, c), e (r + 1, c + 1),
// -1 where the scanner saw nothing: four valid give two triangles split along the
// shorter diagonal (a-e on a tie), three give one; wound as Stanford's triangulations of
// these images are; a triangle with an edge beyond the limit (a depth jump) is dropped.
void RangeGrid::emit_cell(std::vector<Face>& faces, std::int64_t a, std::int64_t b, std::int64_t d,
                          std::int64_t e) const {
  auto tri = [&](std::int64_t x, std::int64_t y, std::int64_t z) {
    if (dist2(x, y) > limit2_ || dist2(y, z) > limit2_ || dist2(z, x) > limit2_) return;
    faces.push_back({static_cast<std::uint32_t>(x), static_cast<std::uint32_t>(y), static_cast<std::uint32_t>(z)});
  };
  const int valid = (a >= 0) + (b >= 0) + (d >= 0) + (e >= 0);
  if (valid == 4) {
    if (dist2(a, e) <= dist2(b, d)) {
      tri(a, e, d);
      tri(a, b, e);
    } else {
      tri(a, b, d);
      tri(b, e, d);
    }
  } else if (valid == 3) {
    if (a < 0) tri(b, e, d);
    else if (b < 0) tri(a, e, d);
    else if (d < 0) tri(a, b, e);
    else tri(a, b, d);
  }
}

}  // namespace metro::detail
