// The nearest-point engine's bins (bin_query.h): the candidates of a bin.

#include "index/bin_query.h"

#include <cmath>

namespace metro {

// The candidates for samples in `wbox` (world) and `fbox` (frame): the faces gathered from
// the cells within `reach` of wbox whose bound over fbox is at most reach, in increasing
// order of it, into es.bin_set (`tol`: the bin's rounding tolerance). False if the reach
// spans too many cells.
template <bool planar>
bool bin_candidates(const MemoryIndex& index, EngineState& es, const BinFrame& fr, const Box3& wbox, const Box3& fbox,
                    double reach, double tol) {
  constexpr int nf = planar ? 3 : 4;  // coefficients of a plane: f0, fU, fV (and fN off-plane)
  Box3 cells = wbox;
  const Vec3 grow{reach + tol, reach + tol, reach + tol};
  cells.lo = cells.lo - grow;
  cells.hi = cells.hi + grow;
  es.gathered.clear();
  if (!index.gather(cells, kBinMaxCells, es.gathered, *es.scratch)) return false;
  const double r2 = (reach + tol) * (reach + tol);
  // Over the frame box (planar: z within rounding of 0), an affine function
  // f0 + x fU + y fV + z fN ranges over its centre value +- |fU| hx + |fV| hy + |fN| hz.
  const double cx = 0.5 * (fbox.lo.x + fbox.hi.x), cy = 0.5 * (fbox.lo.y + fbox.hi.y);
  const double hx = 0.5 * (fbox.hi.x - fbox.lo.x), hy = 0.5 * (fbox.hi.y - fbox.lo.y);
  const double cz = 0.5 * (fbox.lo.z + fbox.hi.z), hz = 0.5 * (fbox.hi.z - fbox.lo.z);  // off-plane only
  // The reach box in float, rounded outwards, against the faces' float boxes.
  float rlo[3], rhi[3];
  for (int k = 0; k < 3; ++k) {
    rlo[k] = std::nextafter(static_cast<float>(wbox.lo[k] - (reach + tol)), -INFINITY);
    rhi[k] = std::nextafter(static_cast<float>(wbox.hi[k] + (reach + tol)), INFINITY);
  }
  es.order.clear();
  es.affine.clear();
  for (std::uint32_t t : es.gathered) {
    const GridTriangle& g = index.triangle(t);
    // Its bounding box first: a cheap cut of the faces beyond the reach in some axis.
    if (g.lo[0] > rhi[0] || g.hi[0] < rlo[0] || g.lo[1] > rhi[1] || g.hi[1] < rlo[1] || g.lo[2] > rhi[2] ||
        g.hi[2] < rlo[2])
      continue;
    // Then its planes as functions of the frame (the same for every bin of the face), and
    // their bound over the bin.
    const std::size_t aslot = t & (EngineState::kAffineCache - 1);
    AffinePlanes& af = es.affine_cache[aslot];
    if (af.local != t || af.frame != fr.id) {
      const std::size_t slot = t & (EngineState::kPlaneCache - 1);
      if (es.plane_tag[slot] != t) {
        es.plane_cache[slot] = face_planes(g);
        es.plane_tag[slot] = t;
      }
      const FacePlanes& f = es.plane_cache[slot];
      for (int e = 0; e < 4; ++e) {
        const double* m = e == 0 ? f.n : f.m[e - 1];
        af.f[e][0] = m[0] * fr.o.x + m[1] * fr.o.y + m[2] * fr.o.z - m[3];
        af.f[e][1] = m[0] * fr.U.x + m[1] * fr.U.y + m[2] * fr.U.z;
        af.f[e][2] = m[0] * fr.V.x + m[1] * fr.V.y + m[2] * fr.V.z;
        if constexpr (!planar) af.f[e][3] = m[0] * fr.N.x + m[1] * fr.N.y + m[2] * fr.N.z;  // planar: z = 0
      }
      af.w = f.w;
      af.local = t;
      af.frame = fr.id;
    }
    double lo[4];
    for (int e = 0; e < 4; ++e) {
      double mid = af.f[e][0] + af.f[e][1] * cx + af.f[e][2] * cy;
      double half = std::fabs(af.f[e][1]) * hx + std::fabs(af.f[e][2]) * hy;
      if constexpr (!planar) mid += af.f[e][3] * cz, half += std::fabs(af.f[e][3]) * hz;
      lo[e] = e == 0 ? std::max(0.0, std::max(mid - half, -(mid + half)) - af.w) : mid - half;
    }
    const double E = std::max(std::max(0.0, lo[1]), std::max(lo[2], lo[3]));
    const double b2 = lo[0] * lo[0] + E * E;
    if (b2 > r2) continue;
    // A copy: another face of the bin may take the same cache slot.
    es.order.push_back({b2, static_cast<std::uint32_t>(es.affine.size())});
    es.affine.push_back(af);
  }
  // Few: an insertion sort.
  for (std::size_t q = 1; q < es.order.size(); ++q)
    for (std::size_t m = q; m > 0 && es.order[m] < es.order[m - 1]; --m) std::swap(es.order[m], es.order[m - 1]);
  const std::size_t nc = es.order.size();
  BinCandidates& cs = es.bin_set;
  cs.resize(nc, nf);
  if (es.lb2.size() < cs.blocks * kLanes) es.lb2.resize(cs.blocks * kLanes);
  for (std::size_t q = 0; q < nc; ++q) {
    const AffinePlanes& af = es.affine[es.order[q].second];
    cs.bl[q] = std::sqrt(es.order[q].first);
    cs.loc[q] = af.local;
    // The face's plane without its slab: |P| exceeds the slab's distance by at most w,
    // which half the tolerance covers; a face whose w does not fit in it (a normal rounded
    // far off: near a sliver) has its plane left out (zeros), its bound from the edges alone.
    const bool plane = af.w <= 0.5 * tol;
    double* col = cs.column(q, nf);
    for (int e = 0; e < 4; ++e)
      for (int k = 0; k < nf; ++k) col[(nf * e + k) * kLanes] = e == 0 && !plane ? 0.0 : af.f[e][k];
  }
  // The padding: a bound of 1e300, never the least.
  for (std::size_t q = nc; q < cs.blocks * kLanes; ++q) cs.column(q, nf)[0] = 1e150;
  return true;
}

template bool bin_candidates<true>(const MemoryIndex&, EngineState&, const BinFrame&, const Box3&, const Box3&, double, double);
template bool bin_candidates<false>(const MemoryIndex&, EngineState&, const BinFrame&, const Box3&, const Box3&, double, double);

}  // namespace metro
