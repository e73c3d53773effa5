// The cells of a FaceGrid: a triangle's overlap with a cell, the cell size, and the
// cutting and sorting of a build's references (face_grid_cells.h); the grid's tree and
// queries are in face_grid.cpp, the only unit that includes OpenVDB.

#include "index/face_grid_cells.h"

#include <algorithm>
#include <cmath>

#include "metro/core/error.h"
#include "metro/core/morton.h"

namespace metro {

CellOverlap::CellOverlap(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& h) : a_(a), b_(b), c_(c), half_(h) {
  lo_box_ = min(min(a, b), c);
  hi_box_ = max(max(a, b), c);
  const Vec3 e[3] = {b - a, c - b, a - c};
  // Projections relative to corner a, as the cells' centres will be: a scan far from the
  // origin keeps the precision of its offsets, not of its absolute coordinates.
  const Vec3 ab = b - a, ac = c - a;
  int k = 0;
  auto axis = [&](const Vec3& u) {
    const double pa = 0, pb = dot(u, ab), pc = dot(u, ac);
    axis_[k] = u;
    lo_[k] = std::min({pa, pb, pc});
    hi_[k] = std::max({pa, pb, pc});
    r_[k] = h.x * std::fabs(u.x) + h.y * std::fabs(u.y) + h.z * std::fabs(u.z);
    ++k;
  };
  axis(cross(e[0], e[1]));
  for (const Vec3& ed : e) {
    axis({0, -ed.z, ed.y});
    axis({ed.z, 0, -ed.x});
    axis({-ed.y, ed.x, 0});
  }
}

bool CellOverlap::operator()(const Vec3& center) const {
  for (int k = 0; k < 3; ++k)
    if (lo_box_[k] - center[k] > half_[k] || hi_box_[k] - center[k] < -half_[k]) return false;
  if (inside(a_, center) || inside(b_, center) || inside(c_, center)) return true;
  const Vec3 d = center - a_;
  for (int k = 0; k < 10; ++k) {
    const double p = dot(axis_[k], d);
    if (lo_[k] - p > r_[k] || hi_[k] - p < -r_[k]) return false;
  }
  return true;
}

bool triangle_box_overlap(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& center, const Vec3& half) {
  return CellOverlap(a, b, c, half)(center);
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

namespace detail {

namespace {

// Stable LSD radix sort by cell key (the keys' `bits` low bits), 11 bits a pass.
void sort_by_cell(UninitVector<CellRef>& v, UninitVector<CellRef>& tmp, int bits) {
  tmp.resize(v.size());
  constexpr int kDigit = 11;
  for (int shift = 0; shift < bits; shift += kDigit) {
    std::vector<std::size_t> count((1u << kDigit) + 1, 0);
    for (const CellRef& r : v) ++count[((r.key >> shift) & ((1u << kDigit) - 1)) + 1];
    for (std::size_t i = 1; i < count.size(); ++i) count[i] += count[i - 1];
    for (const CellRef& r : v) tmp[count[(r.key >> shift) & ((1u << kDigit) - 1)]++] = r;
    v.swap(tmp);
  }
}

}  // namespace

void cut_block(const std::vector<StoredTriangle>& triangles, std::size_t i0, const CellFrame& f, GridTriangle* tris,
               std::uint32_t* ids, BlockRefs& out) {
  for (std::size_t j = 0; j < triangles.size(); ++j) {
    const std::size_t i = i0 + j;
    const StoredTriangle& st = triangles[j];
    tris[i] = prepare_triangle(st.v[0], st.v[1], st.v[2]);
    ids[i] = st.face;
    const GridTriangle& t = tris[i];
    for (const auto& v : st.v) out.scale = std::max({out.scale, std::fabs(v.x), std::fabs(v.y), std::fabs(v.z)});
    int lo[3], hi[3];
    bool clamped = false;
    for (int k = 0; k < 3; ++k) {
      double mn = std::min({t.a[k], t.b[k], t.c[k]}) - f.eps, mx = std::max({t.a[k], t.b[k], t.c[k]}) + f.eps;
      const int l = cell_of(mn, f.origin[k], f.inv_cell), h = cell_of(mx, f.origin[k], f.inv_cell);
      lo[k] = std::max(l, f.lo[k]);
      hi[k] = std::min(h, f.hi[k]);
      clamped = clamped || lo[k] != l || hi[k] != h;
    }
    if (lo[0] > hi[0] || lo[1] > hi[1] || lo[2] > hi[2]) continue;
    for (int k = 0; k < 3; ++k) out.lo[k] = std::min(out.lo[k], lo[k]);
    auto add = [&](int x, int y, int z) {
      out.cells.insert(out.cells.end(), {x, y, z});
      out.local.push_back(static_cast<std::uint32_t>(i));
    };
    const int spans = (hi[0] - lo[0]) + (hi[1] - lo[1]) + (hi[2] - lo[2]);
    if (spans == 0) {
      add(lo[0], lo[1], lo[2]);
      continue;
    }
    // Two cells along one axis and one along the others (about half the faces of a
    // scan): the corner with the least coordinate on that axis lies in the first cell
    // (grown by eps), the one with the greatest in the second, so the triangle meets
    // both and needs no overlap test. Not when the region cut the range.
    if (spans == 1 && !clamped) {
      add(lo[0], lo[1], lo[2]);
      add(hi[0], hi[1], hi[2]);
      continue;
    }
    const CellOverlap overlaps(t.a, t.b, t.c, f.half);
    for (int z = lo[2]; z <= hi[2]; ++z)
      for (int y = lo[1]; y <= hi[1]; ++y)
        for (int x = lo[0]; x <= hi[0]; ++x)
          if (overlaps({f.origin.x + (x + 0.5) * f.cell, f.origin.y + (y + 0.5) * f.cell, f.origin.z + (z + 0.5) * f.cell}))
            add(x, y, z);
  }
}

UninitVector<CellRef> sorted_refs(const std::vector<BlockRefs>& blocks, const int glo[3]) {
  std::size_t total = 0;
  for (const BlockRefs& b : blocks) total += b.local.size();
  UninitVector<CellRef> refs, sort_tmp;
  refs.reserve(total);
  std::int64_t span = 1;
  for (const BlockRefs& b : blocks)
    for (std::size_t r = 0; r < b.local.size(); ++r) {
      const std::int64_t x = std::int64_t(b.cells[3 * r]) - glo[0], y = std::int64_t(b.cells[3 * r + 1]) - glo[1],
                         z = std::int64_t(b.cells[3 * r + 2]) - glo[2];
      span = std::max({span, x + 1, y + 1, z + 1});
      refs.push_back({morton3(static_cast<std::uint64_t>(x), static_cast<std::uint64_t>(y), static_cast<std::uint64_t>(z)),
                      b.local[r]});
    }
  int bits = 0;
  while ((std::int64_t(1) << bits) < span) ++bits;
  // cell_size_for() keeps a mesh within 2^20 cells an axis.
  if (bits > 21) throw InternalError("FaceGrid: more than 2^21 cells along an axis");
  sort_by_cell(refs, sort_tmp, 3 * bits);
  return refs;
}

}  // namespace detail

}  // namespace metro
