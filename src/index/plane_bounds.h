#pragma once
// Plane bounds: lower bounds of the distance from a point to a triangle at a few
// multiplications, exact inside the face and on an edge (the nearest-point engine's bins,
// bin_query.cpp). A face's planes as affine functions of a bin's frame, the candidates' table
// in blocks of kLanes for a vectorised loop, and the loop itself.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "metro/index/face_grid.h"
#include "metro/sampling/sample_faces.h"

namespace metro {

// A face T's plane and its three edges' outward planes within it (unit normals n, m_e
// with m_e . n = 0): for a point p, with P = |n . p - k| - w (T lies in the slab of half
// width w about n . x = k: w is 0 up to the rounding of n) and E the largest
// m_e . p - k_e (T lies behind each), d(p, T)^2 >= max(P, 0)^2 + max(E, 0)^2: exact where
// the nearest point is inside the face or on an edge, a little less at a corner. Computed
// once per face for the bins in which it comes (a direct-mapped cache).
struct FacePlanes {
  double n[4];
  double m[3][4];
  double w;
};
// A face's planes as affine functions f0 + x fU + y fV (+ z fN) of a frame, computed once
// for all the bins of a large face (a direct-mapped cache, tagged by face and frame).
struct AffinePlanes {
  double f[4][4];  // f0, fU, fV, fN
  double w;        // FacePlanes::w
  std::uint32_t local = std::numeric_limits<std::uint32_t>::max();
  std::uint64_t frame = 0;
};

// A bin's candidates in increasing order of their bound over the bin (bl), with their
// planes as functions of the frame in blocks of kLanes candidates: block b holds the
// nf x 4 fields of candidates [kLanes b, kLanes b + kLanes), field by field, each field
// kLanes values, so that bounds_at's loop has no remainder, whatever the count (a few to
// a few tens). The last block's padding is zeros but for a plane offset of 1e150: its
// bound, 1e300, is never the least.
constexpr std::size_t kLanes = 4;
struct BinCandidates {
  std::vector<double> bl;
  std::vector<std::uint32_t> loc;
  std::vector<double> soa;
  std::size_t n = 0, blocks = 0;
  void resize(std::size_t count, int nf) {
    n = count;
    blocks = (count + kLanes - 1) / kLanes;
    bl.resize(count);
    loc.resize(count);
    soa.assign(static_cast<std::size_t>(nf) * 4 * kLanes * blocks, 0.0);
  }
  // Candidate q's first field (the others follow every kLanes values).
  double* column(std::size_t q, int nf) { return soa.data() + q / kLanes * static_cast<std::size_t>(4 * nf) * kLanes + q % kLanes; }
};

// The offsets come from the corners themselves (the largest m . v, the extent of n . v,
// from the corners' differences, which are exact to their own rounding), so that the bound
// holds whatever the rounding of the normals.
inline FacePlanes face_planes(const GridTriangle& t) {
  FacePlanes f{};
  if (!(t.inv_det > 0)) return f;  // a sliver: the bound is 0, the face always tested
  const Vec3 ab = t.b - t.a, ac = t.c - t.a;
  Vec3 n = cross(ab, ac);
  n = n / norm(n);
  const double db = dot(n, ab), dc = dot(n, ac);
  const double lo = std::min({0.0, db, dc}), hi = std::max({0.0, db, dc});
  f.n[0] = n.x, f.n[1] = n.y, f.n[2] = n.z, f.n[3] = dot(n, t.a) + 0.5 * (lo + hi);
  f.w = 0.5 * (hi - lo);
  const Vec3 v[3] = {t.a, t.b, t.c};
  for (int e = 0; e < 3; ++e) {
    const Vec3& o = v[e];
    const Vec3 d = v[(e + 1) % 3] - o;
    Vec3 m = cross(d, n);
    m = m / norm(m);
    if (dot(m, v[(e + 2) % 3] - o) > 0) m = -m;  // the third corner behind: m . (v - o) <= 0
    f.m[e][0] = m.x, f.m[e][1] = m.y, f.m[e][2] = m.z, f.m[e][3] = dot(m, o) + std::max(0.0, dot(m, d));
  }
  return f;
}

// The bounds of FacePlanes at the point (x, y, z) of a bin's frame, for the
// candidates of `blocks` blocks (BinCandidates), whose planes are affine
// functions f0 + x fU + y fV (+ z fN off the frame's plane: NF = 4 coefficients, else 3)
// there, squared, into lb2 (a multiple of kLanes long): a loop of whole blocks, which the
// compiler vectorises. Returns the first candidate of least bound (the padding's is huge;
// blocks x kLanes if every bound is NaN). The slab's half width w is left out (see
// settle_bin: it is within the tolerance, or the plane is 0).
// GCC's vector extension: a pair of doubles (SSE2, the baseline), the same at any address
// of a double and aliasing doubles (as SSE's own __m128d), and a pair's comparison mask.
typedef double V2 __attribute__((vector_size(16)));
typedef double V2u __attribute__((vector_size(16), aligned(8), __may_alias__));
typedef long long M2 __attribute__((vector_size(16)));

template <int NF>
std::size_t bounds_at(const double* __restrict f, std::size_t blocks, double x, double y, double z,
                      double* __restrict lb2) {
  constexpr std::size_t L = kLanes;
  // A block is two pairs. (GCC left the plain loop scalar once it had to track the least
  // bound too, and lowers 4-double vectors to scalars without AVX.)
  using V = V2;
  using Vu = V2u;
  constexpr std::size_t W = 2, H = L / W;
  auto load = [](const double* g) -> V { return *reinterpret_cast<const Vu*>(g); };
  auto plane = [&](const double* g) -> V {
    const V v = load(g) + load(g + L) * x + load(g + 2 * L) * y;
    if constexpr (NF == 4) return v + load(g + 3 * L) * z;
    else return v;
  };
  const V zero = {0, 0};
  const double inf = std::numeric_limits<double>::infinity();
  V least[H];
  for (std::size_t h = 0; h < H; ++h) least[h] = V{inf, inf};
  double* const out = lb2;
  for (std::size_t b = 0; b < blocks; ++b, f += 4 * NF * L, lb2 += L) {
    for (std::size_t h = 0; h < H; ++h) {
      const double* g = f + W * h;
      const V P = plane(g), E0 = plane(g + NF * L), E1 = plane(g + 2 * NF * L), E2 = plane(g + 3 * NF * L);
      V E = E0 > zero ? E0 : zero;
      E = E1 > E ? E1 : E;
      E = E2 > E ? E2 : E;
      const V v = P * P + E * E;
      *reinterpret_cast<Vu*>(lb2 + W * h) = v;
      least[h] = v < least[h] ? v : least[h];
    }
  }
  double m = least[0][0];
  for (std::size_t q = 1; q < L; ++q) m = least[q / W][q % W] < m ? least[q / W][q % W] : m;
  std::size_t q = 0;
  while (q < blocks * L && !(out[q] == m)) ++q;
  return q;
}

// How many of the bounds lb2 (blocks x kLanes of them, padding included) are not above l2
// (a NaN is not): a vectorised count, which spares the candidates' loop when only the
// least bound is within a sample's best.
inline std::size_t count_within(const double* __restrict lb2, std::size_t blocks, double l2) {
  const V2 limit = {l2, l2};
  M2 above = {0, 0};
  for (std::size_t h = 0; h < blocks * kLanes; h += 2) above += *reinterpret_cast<const V2u*>(lb2 + h) > limit;
  return blocks * kLanes - static_cast<std::size_t>(-(above[0] + above[1]));
}

// Orthonormal axes for the bins' bounds: a large pivot face's lattice frame and normal.
struct BinFrame {
  Vec3 o, U, V, N;
  std::uint64_t id;  // distinct for every frame a thread makes (EngineState::frames)
};

inline BinFrame bin_frame(const FaceFrame& f, const Triangle& t, std::uint64_t id) {
  if (!f.valid || !(f.H > 0)) return {t[0], {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, id};
  return {f.o, f.U, f.V, cross(f.U, f.V), id};
}

}  // namespace metro
