#include "compare/side_runner.h"

#include <oneapi/tbb/blocked_range.h>
#include <oneapi/tbb/enumerable_thread_specific.h>
#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/task_arena.h>

#include <malloc.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <future>
#include <type_traits>

#include "metro/index/embree_index.h"
#include "metro/core/error.h"
#include "index/nearest_index.h"

namespace metro {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

constexpr std::size_t kFacesPerBlock = 64;
// A bin's reach is the previous bin's largest distance x kBinMargin + kBinSlack x tile.
constexpr double kBinMargin = 1.1, kBinSlack = 0.02;
// Small faces are merged into groups of at most half a tile a side (settle_bin; a tile for
// settle_group).
constexpr double kMerge = 0.5;
constexpr std::size_t kSampleBytes = 12 + 8 + 8 + 8 + 8;    // position, distance, face, weight, raster
constexpr std::size_t kAggregateBytes = 8 + 8 + 8 + 8 + 4;  // face, sum, weight, max, count

struct ThreadState {
  std::unique_ptr<NearestIndex::Scratch> scratch;
  SideAccumulator acc;
  std::uint64_t tested = 0;
  NearestIndex::Hint hint;
  std::vector<Sample> samples;
  std::vector<double> error;  // signed error of each sample
  std::vector<std::uint32_t> face_begin;  // per face of the block, its first sample
  std::vector<Vec3> normals;              // per face of the block
  // Grouping scratch.
  std::vector<std::pair<std::uint64_t, std::uint32_t>> bins;
  std::vector<std::uint32_t> group;
  std::vector<std::vector<std::uint32_t>> columns;  // a band's bins (scan conversion)
  std::vector<NearestIndex::Candidate> candidates;
  std::vector<Vec3> planes;  // per candidate: the unit normal u of its plane bound
  std::vector<double> tilt;  // per candidate: the plane bound's error per unit of |p - c|
  std::vector<NearestHit> hits;
  std::vector<std::uint32_t> keep;  // the candidates kept for a run of samples
  std::vector<double> kd, kux, kuy, kuz, kt;  // theirs, as arrays: d(c, T), u, tilt
  std::vector<StoredTriangle> block;  // the block's faces, when the thread reads them from the store
  // Bin scratch (settle_bin): the samples in the frame, the faces gathered from the cells.
  std::vector<double> fx, fy, fz;
  std::vector<std::uint32_t> gathered;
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
  static constexpr std::size_t kPlaneCache = 2048;
  std::vector<FacePlanes> plane_cache = std::vector<FacePlanes>(kPlaneCache);
  std::vector<std::uint32_t> plane_tag = std::vector<std::uint32_t>(kPlaneCache, std::numeric_limits<std::uint32_t>::max());
  // A face's planes as affine functions f0 + x fU + y fV (+ z fN) of a frame, computed once
  // for all the bins of a large face (a direct-mapped cache, tagged by face and frame).
  struct Affine {
    double f[4][4];  // f0, fU, fV, fN
    double w;        // FacePlanes::w
    std::uint32_t local = std::numeric_limits<std::uint32_t>::max();
    std::uint64_t frame = 0;
  };
  static constexpr std::size_t kAffineCache = 1024;
  std::vector<Affine> affine_cache = std::vector<Affine>(kAffineCache);
  std::uint64_t frames = 0;  // frames made so far: their ids
  std::vector<Affine> affine;  // the bin's candidates', before the sort
  std::vector<double> lb2;  // per candidate, its bound at the sample (squared)
  std::vector<std::pair<std::uint32_t, NearestHit>> late;  // samples not settled by the first reach
  std::vector<std::pair<double, std::uint32_t>> order;  // (squared bound, face)
  // A bin's candidates in increasing order of their bound over the bin (bl), with their
  // planes as functions of the frame in blocks of kLanes candidates: block b holds the
  // nf x 4 fields of candidates [kLanes b, kLanes b + kLanes), field by field, each field
  // kLanes values, so that bounds_at's loop has no remainder, whatever the count (a few to
  // a few tens). The last block's padding is zeros but for a plane offset of 1e150: its
  // bound, 1e300, is never the least.
  static constexpr std::size_t kLanes = 4;
  struct Candidates {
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
  Candidates bin_set;
  double bin_delta = -1;  // the previous bin's reach: its largest distance, with a margin
  double last_d0 = -1;  // the previous group's distance to the other mesh
  bool check = false;   // CompareOptions::check_groups
};

struct BlockOut {
  std::vector<float> position;
  std::vector<double> distance, weight;
  std::vector<std::uint64_t> face;
  std::vector<std::int32_t> raster;
  std::vector<std::uint64_t> agg_face;
  std::vector<double> agg_sum, agg_weight, agg_max;
  std::vector<std::uint32_t> agg_count;
  Box3 bounds;
};

template <class T>
void append(std::vector<T>& to, const std::vector<T>& from) {
  to.insert(to.end(), from.begin(), from.end());
}

// The signed error of a sample (SPEC.md): the sign of N_p . (p' - p) with the pivot's face
// normal, or of n(p') . (p - p') with the reference's pseudo-normal; >= 0 is positive. A
// dot product that is zero in exact arithmetic (p' on the pivot's plane: a sample on an
// edge of the pivot whose nearest point is beside it) comes out as rounding noise of either
// sign, so anything within 1e-12 of the vectors' lengths counts as zero.
template <class Index>
inline double signed_error(const Index& index, const NearestHit& hit, const NearestIndex::Hint& hint,
                           NearestIndex::Scratch& scratch, const Vec3& p, const Vec3& pivot_normal, SignFrom from) {
  const double e = std::sqrt(hit.d2);
  if (e == 0) return 0.0;
  const Vec3 n = from == SignFrom::pivot ? pivot_normal : index.pseudo_normal(hit, hint, scratch);
  const Vec3 v = from == SignFrom::pivot ? hit.point - p : p - hit.point;
  const double s = dot(n, v);
  // s >= -1e-12 |n| e, without a square root.
  return s >= 0 || s * s <= 1e-24 * dot(n, n) * hit.d2 ? e : -e;
}

// CompareOptions::check_groups: a grouped answer must be exactly (distance and face) what
// the sample's own query gives.
// (The test is out of line, the common case inline: no call when checks are off.)
template <class Index>
__attribute__((noinline)) void recheck_answer(const Index& index, ThreadState& ts, const Vec3& p, const NearestHit& best,
                                              const char* what) {
  NearestIndex::Hint fresh;
  std::uint64_t unused = 0;
  const NearestHit ref = index.nearest(p, fresh, *ts.scratch, unused);
  if (ref.d2 != best.d2 || ref.face != best.face)
    throw std::logic_error(std::string("a sample's ") + what + " answer (face " + std::to_string(best.face) +
                           ") differs from its own query's (face " + std::to_string(ref.face) + ")");
}
template <class Index>
inline void check_answer(const Index& index, ThreadState& ts, const Vec3& p, const NearestHit& best, const char* what) {
  if (ts.check) recheck_answer(index, ts, p, best, what);
}

// Settles the samples `group` of ts.samples at once. With c the group's centre and r its
// radius, the nearest face T0 to c at d0 bounds every sample's distance by d0 + r, so only
// faces within d0 + 2r of c can be nearest to any sample of the group
// (d(p, T) >= d(c, T) - |p - c|). Those candidates are found once and sorted by d(c, T);
// each sample tests them in that order, skipping those whose plane bound (below) already
// exceeds its best, until d(c, T) - |p - c| does. Exact: the answer is the same as one
// query per sample, since a face left out is strictly farther than the best.
template <class Index, class Finish>
void settle_group(const Index& index, ThreadState& ts, const std::vector<std::uint32_t>& group, double tile,
                  Finish&& finish) {
  auto per_sample = [&]() {
    for (std::uint32_t k : group) finish(k, index.nearest(ts.samples[k].p, ts.hint, *ts.scratch, ts.tested));
  };
  if (group.size() == 1) return per_sample();
  Vec3 c;
  for (std::uint32_t k : group) c += ts.samples[k].p;
  c = c / static_cast<double>(group.size());
  double r = 0;
  for (std::uint32_t k : group) r = std::max(r, norm2(ts.samples[k].p - c));
  r = std::sqrt(r);
  // The range: faces within d0 + 2r of c. Distances vary smoothly from group to group, so
  // the last group's d0 is tried first: if the nearest candidate found proves the range
  // wide enough, one query suffices.
  ts.candidates.clear();
  bool complete = false;
  if (ts.last_d0 >= 0) {
    const double guess = (ts.last_d0 + 2 * r) * 1.1 + 1e-300;
    index.within(c, guess * guess, ts.candidates, *ts.scratch, ts.tested);
    double dmin = std::numeric_limits<double>::infinity();
    for (const auto& cand : ts.candidates) dmin = std::min(dmin, cand.d);
    complete = (dmin + 2 * r) * (1 + 1e-9) <= guess;
    if (complete) ts.last_d0 = dmin;
  }
  if (!complete) {
    const double d0 = std::sqrt(index.nearest(c, ts.hint, *ts.scratch, ts.tested).d2);
    // Far from the other mesh the candidate shell would be wide: query each sample.
    if (!(d0 <= 4 * tile)) {
      ts.last_d0 = -1;
      return per_sample();
    }
    ts.last_d0 = d0;
    const double R = (d0 + 2 * r) * (1 + 1e-9) + 1e-300;
    ts.candidates.clear();
    index.within(c, R * R, ts.candidates, *ts.scratch, ts.tested);
  }
  if (ts.candidates.size() > 128) return per_sample();
  std::sort(ts.candidates.begin(), ts.candidates.end());
  // Each candidate T lies behind the plane through its closest point q to c, normal to
  // u = (c - q) / |c - q| (q is the nearest point of a convex set), so for any sample p,
  // d(p, T) >= d(c, T) + (p - c) . u: a bound far tighter than d(c, T) - |p - c| when p
  // spreads across the surface. Faces whose bound exceeds the best so far are skipped.
  // Both bounds are weakened by their rounding error (q's coordinates are rounded at the
  // scale M of the coordinates, which tilts u by about eps M / d(c, T)), so that a face
  // as near as the best, or nearer by a rounding, is never skipped: ties still go to the
  // lowest face id, the same as with one query per sample.
  const double eps = 64 * std::numeric_limits<double>::epsilon();
  const double M = std::max({std::fabs(c.x), std::fabs(c.y), std::fabs(c.z)}) + ts.candidates.back().d + r;
  ts.planes.resize(ts.candidates.size());
  ts.tilt.resize(ts.candidates.size());
  for (std::size_t m = 0; m < ts.candidates.size(); ++m) {
    const auto& cand = ts.candidates[m];
    ts.planes[m] = cand.d > 0 ? (c - cand.point) / cand.d : Vec3{};
    ts.tilt[m] = cand.d > 0 ? eps * (1 + M / cand.d) : 0.0;
  }
  // The samples are then settled in runs of kRun (neighbours: a face's lattice, or
  // consecutive faces). Pass 1: every sample of the run against one candidate, the one
  // that answered the previous run's last sample (at first T0, the nearest to c). The
  // largest of those distances, U, bounds every answer of the run: a candidate whose
  // plane bound over the run's box exceeds U is nearest to none of them and is dropped
  // for the run (over the box, min (p - c) . u is a sum of one term per axis). Pass 2:
  // each sample of the run against the candidates kept, with its own bounds.
  constexpr std::size_t kRun = 16;
  const std::size_t n = group.size(), nc = ts.candidates.size();
  ts.hits.resize(n);
  std::uint32_t first = 0;  // the candidate tested first
  for (std::size_t r0 = 0; r0 < n; r0 += kRun) {
    const std::size_t r1 = std::min(n, r0 + kRun);
    Box3 box;  // of p - c over the run
    double U = 0, rr = 0;
    for (std::size_t i = r0; i < r1; ++i) {
      const Vec3 pc = ts.samples[group[i]].p - c;
      ts.hits[i] = NearestHit();
      index.test(ts.samples[group[i]].p, ts.candidates[first], ts.hits[i], *ts.scratch);
      U = std::max(U, ts.hits[i].d2);
      box.add(pc);
      rr = std::max(rr, norm2(pc));
    }
    ts.tested += r1 - r0;
    rr = std::sqrt(rr);
    U = std::sqrt(U) + eps * (M + r);
    ts.keep.clear();
    for (std::size_t m = 0; m < nc; ++m) {
      const auto& cand = ts.candidates[m];
      if (cand.d - rr > U) break;
      if (m == first) continue;
      if (cand.d > 0) {
        const Vec3& u = ts.planes[m];
        const double low = (u.x >= 0 ? u.x * box.lo.x : u.x * box.hi.x) + (u.y >= 0 ? u.y * box.lo.y : u.y * box.hi.y) +
                           (u.z >= 0 ? u.z * box.lo.z : u.z * box.hi.z);
        if (cand.d + low - rr * ts.tilt[m] > U) continue;
      }
      ts.keep.push_back(static_cast<std::uint32_t>(m));
    }
    const std::size_t nk = ts.keep.size();
    for (auto* v : {&ts.kd, &ts.kux, &ts.kuy, &ts.kuz, &ts.kt}) v->resize(nk);
    for (std::size_t q = 0; q < nk; ++q) {
      const std::uint32_t m = ts.keep[q];
      ts.kd[q] = ts.candidates[m].d;
      ts.kux[q] = ts.planes[m].x;
      ts.kuy[q] = ts.planes[m].y;
      ts.kuz[q] = ts.planes[m].z;
      ts.kt[q] = ts.tilt[m];
    }
    std::uint32_t answer = first;  // the candidate that answered the run's last sample
    for (std::size_t i = r0; i < r1; ++i) {
      const std::uint32_t k = group[i];
      const Vec3& p = ts.samples[k].p;
      NearestHit& best = ts.hits[i];
      answer = first;
      if (!ts.keep.empty()) {
        const Vec3 pc = p - c;
        const double delta = norm(pc);
        const double tol = eps * (M + delta);
        // A kept candidate is skipped when either lower bound of d(p, T) exceeds the best
        // so far: d(c, T) - |p - c|, or the plane bound (read from arrays; for a face
        // through c, u and the tilt are 0 and the bound is 0).
        const double* __restrict kd = ts.kd.data();
        const double* __restrict ux = ts.kux.data();
        const double* __restrict uy = ts.kuy.data();
        const double* __restrict uz = ts.kuz.data();
        const double* __restrict kt = ts.kt.data();
        double limit = std::sqrt(best.d2) + tol;
        for (std::size_t q = 0; q < nk; ++q) {
          if (kd[q] - delta > limit) continue;
          if (kd[q] + (pc.x * ux[q] + pc.y * uy[q] + pc.z * uz[q]) - delta * kt[q] > limit) continue;
          const std::uint32_t m = ts.keep[q];
          const double before = best.d2;
          const std::uint32_t before_face = best.face;
          index.test(p, ts.candidates[m], best, *ts.scratch);
          ++ts.tested;
          if (best.d2 != before || best.face != before_face) {
            limit = std::sqrt(best.d2) + tol;
            answer = m;
          }
        }
      }
      check_answer(index, ts, p, best, "group");
      finish(k, best);
    }
    first = answer;
  }
  // The next query that needs the index on its own starts from here.
  ts.hint.part = ts.hits[n - 1].part;
  ts.hint.local = ts.hits[n - 1].local;
}

// The offsets come from the corners themselves (the largest m . v, the extent of n . v,
// from the corners' differences, which are exact to their own rounding), so that the bound
// holds whatever the rounding of the normals.
ThreadState::FacePlanes face_planes(const GridTriangle& t) {
  ThreadState::FacePlanes f{};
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

// The bounds of ThreadState::FacePlanes at the point (x, y, z) of a bin's frame, for the
// candidates of `blocks` blocks (ThreadState::Candidates), whose planes are affine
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
  constexpr std::size_t L = ThreadState::kLanes;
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
std::size_t count_within(const double* __restrict lb2, std::size_t blocks, double l2) {
  const V2 limit = {l2, l2};
  M2 above = {0, 0};
  for (std::size_t h = 0; h < blocks * ThreadState::kLanes; h += 2) above += *reinterpret_cast<const V2u*>(lb2 + h) > limit;
  return blocks * ThreadState::kLanes - static_cast<std::size_t>(-(above[0] + above[1]));
}

// Orthonormal axes for the bins' bounds: a large pivot face's lattice frame and normal.
struct BinFrame {
  Vec3 o, U, V, N;
  std::uint64_t id;  // distinct for every frame a thread makes (ThreadState::frames)
};

BinFrame bin_frame(const FaceFrame& f, const Triangle& t, std::uint64_t id) {
  if (!f.valid || !(f.H > 0)) return {t[0], {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, id};
  return {f.o, f.U, f.V, cross(f.U, f.V), id};
}

// Settles the samples `bin` with the grid's own cells: a block of one large face's lattice
// (`planar`: the frame is the face's, the samples on its plane) or the samples of a few
// small neighbouring faces (the world's axes). The faces touching the cells within a reach
// delta of the bin's box are gathered once: every face within delta of a sample is among
// them. Each keeps, as affine functions of the frame, the planes of ThreadState::
// FacePlanes, whose bound is nearly the exact distance at a few multiplications. Those
// whose bound over the whole bin exceeds delta are dropped, the others sorted by it. Each
// sample computes every candidate's bound at once, tests first the candidate of least
// bound (nearly always its answer), then, in order, those whose bound does not exceed its
// best so far, until the bin's bound does. A best within delta is proven (every face
// nearer is gathered); the samples whose best is farther are settled again with a reach
// doubled each time. delta is the previous bin's largest distance with a margin (at
// first, or after a bin left to settle_group, from one query). Exact: the answer is the
// same as one query per sample, since a face skipped is farther than the best or as far
// with a higher id (bounds are weakened by their rounding). Returns false, having done
// nothing, when the bin is far from the other mesh or its reach spans too many cells.
template <bool planar, class Finish>
bool settle_bin(const MemoryIndex& index, ThreadState& ts, const std::vector<std::uint32_t>& bin, const BinFrame& fr,
                double tile, Finish&& finish) {
  const std::size_t n = bin.size();
  ts.fx.resize(n);
  ts.fy.resize(n);
  ts.fz.resize(n);
  Box3 world, local;
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3& p = ts.samples[bin[i]].p;
    const Vec3 w = p - fr.o;
    const Vec3 f{dot(w, fr.U), dot(w, fr.V), dot(w, fr.N)};
    ts.fx[i] = f.x;
    ts.fy[i] = f.y;
    ts.fz[i] = f.z;
    world.add(p);
    local.add(f);
  }
  double delta = ts.bin_delta;
  if (!(delta >= 0)) {
    // d(p) <= d(c) + |p - c| for every sample p.
    const Vec3 c = world.center();
    const double d0 = std::sqrt(index.nearest(c, ts.hint, *ts.scratch, ts.tested).d2);
    delta = (d0 + 0.5 * world.diagonal()) * (1 + 1e-9);
  }
  if (!(delta <= 4 * tile)) {
    ts.bin_delta = -1;
    return false;
  }
  // Rounding: coordinates (the samples', the frame's origin, the other mesh's corners) are
  // rounded at the scale M, and every bound is within a few roundings of M of its value.
  const double eps = 64 * std::numeric_limits<double>::epsilon();
  const double M = std::max({std::fabs(fr.o.x), std::fabs(fr.o.y), std::fabs(fr.o.z), std::fabs(world.lo.x),
                             std::fabs(world.lo.y), std::fabs(world.lo.z), std::fabs(world.hi.x), std::fabs(world.hi.y),
                             std::fabs(world.hi.z), index.scale()}) +
                   world.diagonal() + 4 * tile;
  // The bounds take the samples on the face's plane (z = 0): their z, rounding noise, is
  // added to the tolerance.
  const double tol = eps * M + (planar ? std::max(std::fabs(local.lo.z), std::fabs(local.hi.z)) : 0.0);

  constexpr int nf = planar ? 3 : 4;  // coefficients of a plane: f0, fU, fV (and fN off-plane)
  // The candidates for samples in `wbox` (world) and `fbox` (frame): the faces gathered from
  // the cells within `reach` of wbox whose bound over fbox is at most reach, in increasing
  // order of it, into ts.bin_set. False if the reach spans too many cells.
  auto candidates = [&](const Box3& wbox, const Box3& fbox, double reach) {
    Box3 cells = wbox;
    const Vec3 grow{reach + tol, reach + tol, reach + tol};
    cells.lo = cells.lo - grow;
    cells.hi = cells.hi + grow;
    ts.gathered.clear();
    if (!index.gather(cells, 64, ts.gathered, *ts.scratch)) return false;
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
    ts.order.clear();
    ts.affine.clear();
    for (std::uint32_t t : ts.gathered) {
      const GridTriangle& g = index.triangle(t);
      // Its bounding box first: a cheap cut of the faces beyond the reach in some axis.
      if (g.lo[0] > rhi[0] || g.hi[0] < rlo[0] || g.lo[1] > rhi[1] || g.hi[1] < rlo[1] || g.lo[2] > rhi[2] ||
          g.hi[2] < rlo[2])
        continue;
      // Then its planes as functions of the frame (the same for every bin of the face), and
      // their bound over the bin.
      const std::size_t aslot = t & (ThreadState::kAffineCache - 1);
      ThreadState::Affine& af = ts.affine_cache[aslot];
      if (af.local != t || af.frame != fr.id) {
        const std::size_t slot = t & (ThreadState::kPlaneCache - 1);
        if (ts.plane_tag[slot] != t) {
          ts.plane_cache[slot] = face_planes(g);
          ts.plane_tag[slot] = t;
        }
        const ThreadState::FacePlanes& f = ts.plane_cache[slot];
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
      ts.order.push_back({b2, static_cast<std::uint32_t>(ts.affine.size())});
      ts.affine.push_back(af);
    }
    // Few: an insertion sort.
    for (std::size_t q = 1; q < ts.order.size(); ++q)
      for (std::size_t m = q; m > 0 && ts.order[m] < ts.order[m - 1]; --m) std::swap(ts.order[m], ts.order[m - 1]);
    const std::size_t nc = ts.order.size();
    ThreadState::Candidates& cs = ts.bin_set;
    cs.resize(nc, nf);
    if (ts.lb2.size() < cs.blocks * ThreadState::kLanes) ts.lb2.resize(cs.blocks * ThreadState::kLanes);
    for (std::size_t q = 0; q < nc; ++q) {
      const ThreadState::Affine& af = ts.affine[ts.order[q].second];
      cs.bl[q] = std::sqrt(ts.order[q].first);
      cs.loc[q] = af.local;
      // The face's plane without its slab: |P| exceeds the slab's distance by at most w,
      // which half the tolerance covers; a face whose w does not fit in it (a normal rounded
      // far off: near a sliver) has its plane left out (zeros), its bound from the edges alone.
      const bool plane = af.w <= 0.5 * tol;
      double* col = cs.column(q, nf);
      for (int e = 0; e < 4; ++e)
        for (int k = 0; k < nf; ++k) col[(nf * e + k) * ThreadState::kLanes] = e == 0 && !plane ? 0.0 : af.f[e][k];
    }
    // The padding: a bound of 1e300, never the least.
    for (std::size_t q = nc; q < cs.blocks * ThreadState::kLanes; ++q) cs.column(q, nf)[0] = 1e150;
    return true;
  };
  // Improves `best` of sample i with the candidates; `skip` is a face already tested. A
  // sample with no best yet tests first the candidate of least bound at it: the bound is
  // exact where the nearest point is inside a face or on an edge, so that is nearly always
  // the answer.
  auto settle = [&](std::size_t i, NearestHit& best, std::uint32_t skip, const ThreadState::Candidates& cs) {
    const Vec3& p = ts.samples[bin[i]].p;
    const double* __restrict bl = cs.bl.data();
    const std::uint32_t* __restrict bloc = cs.loc.data();
    const std::size_t nc = cs.n;
    // Every candidate's bound at p at once (vectorised), then the candidates in order.
    const std::size_t least = bounds_at<nf>(cs.soa.data(), cs.blocks, ts.fx[i], ts.fy[i], ts.fz[i], ts.lb2.data());
    const double* __restrict lb2 = ts.lb2.data();
    bool first = false;
    if (!best.found() && least < nc) {
      index.test(p, bloc[least], best);
      ++ts.tested;
      skip = bloc[least];
      first = true;
    }
    double limit = std::sqrt(best.d2) + tol;
    double l2 = limit * limit;
    // Mostly no other candidate's bound is within the best: nothing more to test.
    if (first && !(lb2[least] > l2) && count_within(lb2, cs.blocks, l2) <= 1) return;
    for (std::size_t q = 0; q < nc; ++q) {
      if (bl[q] > limit) break;
      if (lb2[q] > l2 || bloc[q] == skip) continue;
      const double before = best.d2;
      const std::uint32_t before_face = best.face;
      index.test(p, bloc[q], best);
      ++ts.tested;
      if (best.d2 != before || best.face != before_face) {
        limit = std::sqrt(best.d2) + tol;
        l2 = limit * limit;
      }
    }
  };
  auto check = [&](std::size_t i, const NearestHit& best) { check_answer(index, ts, ts.samples[bin[i]].p, best, "bin"); };

  if (!candidates(world, local, delta)) {
    ts.bin_delta = -1;
    return false;
  }
  constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();
  std::uint32_t answer = kNone;  // the last sample's, the hint for what follows the bin
  double dmax2 = 0;
  ts.late.clear();
  for (std::size_t i = 0; i < n; ++i) {
    NearestHit best;
    settle(i, best, kNone, ts.bin_set);
    answer = best.local;
    if (!(std::sqrt(best.d2) <= delta)) {
      // Not proven by the faces gathered: settled below, with a longer reach.
      ts.late.push_back({static_cast<std::uint32_t>(i), best});
      continue;
    }
    check(i, best);
    dmax2 = std::max(dmax2, best.d2);
    finish(bin[i], best);
  }
  // The late samples: the reach doubles (up to the largest of their bests, which bounds
  // every answer) until each is proven; a reach too wide for the cells, or far from the
  // other mesh, leaves the rest to their own queries.
  for (double reach = delta; !ts.late.empty();) {
    Box3 wl, fl;
    double worst = 0;
    for (const auto& [i, best] : ts.late) {
      wl.add(ts.samples[bin[i]].p);
      fl.add(Vec3{ts.fx[i], ts.fy[i], ts.fz[i]});
      worst = std::max(worst, std::sqrt(best.d2));
    }
    reach = std::min(2 * reach, worst * (1 + 1e-9));
    const bool ok = reach <= 4 * tile && candidates(wl, fl, reach);
    std::size_t kept = 0;
    for (auto& [i, best] : ts.late) {
      if (ok) {
        settle(i, best, best.local, ts.bin_set);
        if (!(std::sqrt(best.d2) <= reach)) {
          ts.late[kept++] = {i, best};
          continue;
        }
      } else {
        NearestIndex::Hint h;
        h.part = 0;
        h.local = best.local;
        best = index.nearest(ts.samples[bin[i]].p, h, *ts.scratch, ts.tested);
      }
      check(i, best);
      dmax2 = std::max(dmax2, best.d2);
      finish(bin[i], best);
    }
    ts.late.resize(kept);
  }
  ts.hint.part = 0;
  ts.hint.local = answer;
  ts.bin_delta = std::sqrt(dmax2) * kBinMargin + kBinSlack * tile;
  return true;
}

// Samples the faces [f0, f1) of `tris` and locates every sample, in coherent groups:
// consecutive faces (the store is in Morton order, so they are neighbours) merged while
// their samples fit in a box of side `tile`, and faces larger than that cut into tiles of
// their lattice. Fills ts.samples, ts.face_begin (per face, its first sample) and
// ts.error (signed, per sample).
template <class Index>
void locate_block(const Index& index, const StoredTriangle* tris, std::size_t f0, std::size_t f1, ThreadState& ts,
                  double tile, const SamplingParams& sp, SignFrom sign) {
  ts.samples.clear();
  ts.face_begin.clear();
  ts.normals.clear();
  for (std::size_t f = f0; f < f1; ++f) {
    ts.face_begin.push_back(static_cast<std::uint32_t>(ts.samples.size()));
    sample_triangle(tris[f].v, tris[f].face, sp, ts.samples);
    ts.normals.push_back(cross(tris[f].v[1] - tris[f].v[0], tris[f].v[2] - tris[f].v[0]));
  }
  ts.face_begin.push_back(static_cast<std::uint32_t>(ts.samples.size()));
  ts.error.resize(ts.samples.size());
  std::uint32_t face = 0;  // of the sample being finished (samples of a group may span faces)
  auto finish = [&](std::uint32_t k, const NearestHit& hit) {
    while (ts.face_begin[face + 1] <= k) ++face;
    while (ts.face_begin[face] > k) --face;
    ts.error[k] = signed_error(index, hit, ts.hint, *ts.scratch, ts.samples[k].p, ts.normals[face], sign);
  };
  // A group: with the index in memory from the grid's cells (settle_bin), otherwise (bricks,
  // a single sample, or a bin settle_bin declines) by range queries.
  auto settle = [&](const std::vector<std::uint32_t>& g, const BinFrame& frame, bool planar) {
    if constexpr (std::is_same_v<Index, MemoryIndex>)
      if (g.size() > 1 && (planar ? settle_bin<true>(index, ts, g, frame, tile, finish)
                                  : settle_bin<false>(index, ts, g, frame, tile, finish)))
        return;
    settle_group(index, ts, g, tile, finish);
  };
  Box3 open;  // the group being formed from small faces
  const double merge = std::is_same_v<Index, MemoryIndex> ? kMerge * tile : tile;  // its largest side
  auto flush = [&]() {
    // Samples of several faces: the world's axes from the first sample, off-plane.
    if (!ts.group.empty())
      settle(ts.group, BinFrame{ts.samples[ts.group[0]].p, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, ++ts.frames}, false);
    ts.group.clear();
    open = Box3();
  };
  for (std::size_t f = 0; f + f0 < f1; ++f) {
    const std::uint32_t s0 = ts.face_begin[f], s1 = ts.face_begin[f + 1];
    if (s0 == s1) continue;
    Box3 box;
    for (std::uint32_t k = s0; k < s1; ++k) box.add(ts.samples[k].p);
    const Vec3 ext = box.size();
    if (std::max({ext.x, ext.y, ext.z}) <= tile) {
      Box3 merged = open;
      merged.add(box);
      const Vec3 m = merged.size();
      if (std::max({m.x, m.y, m.z}) > merge) flush();
      open.add(box);
      for (std::uint32_t k = s0; k < s1; ++k) ts.group.push_back(k);
      continue;
    }
    flush();
    // A large face: bins of side `tile` in its plane, each a group.
    if (!sp.montecarlo) {
      // Scan conversion: the samples are the face's lattice (i, j), row after row of j,
      // i increasing along a row. A bin is a block of n x n lattice points (n h about the
      // tile), so a band of n rows gives its bins, left to right, without a sort.
      const auto n = std::max<std::int32_t>(1, static_cast<std::int32_t>(std::lround(tile / sp.h)));
      const BinFrame frame = bin_frame(face_frame(tris[f0 + f].v), tris[f0 + f].v, ++ts.frames);
      for (std::uint32_t k = s0; k < s1;) {
        const std::int32_t band = ts.samples[k].j / n;
        std::uint32_t e = k;
        std::int32_t columns = 0;
        for (; e < s1 && ts.samples[e].j / n == band; ++e) columns = std::max(columns, ts.samples[e].i / n + 1);
        if (ts.columns.size() < static_cast<std::size_t>(columns)) ts.columns.resize(columns);
        for (std::int32_t b = 0; b < columns; ++b) ts.columns[b].clear();
        for (std::uint32_t m = k; m < e; ++m) ts.columns[ts.samples[m].i / n].push_back(m);
        for (std::int32_t b = 0; b < columns; ++b)
          if (!ts.columns[b].empty()) settle(ts.columns[b], frame, true);
        k = e;
      }
      continue;
    }
    const FaceFrame fr = face_frame(tris[f0 + f].v);
    const BinFrame frame = bin_frame(fr, tris[f0 + f].v, ++ts.frames);
    ts.bins.clear();
    for (std::uint32_t k = s0; k < s1; ++k) {
      const Vec3 d = ts.samples[k].p - fr.o;
      const auto bu = static_cast<std::uint64_t>(std::max(0.0, std::floor(dot(d, fr.U) / tile)));
      const auto bv = static_cast<std::uint64_t>(std::max(0.0, std::floor(dot(d, fr.V) / tile)));
      ts.bins.push_back({(bv << 32) | (bu & 0xffffffffu), k});
    }
    std::sort(ts.bins.begin(), ts.bins.end());
    for (std::size_t i = 0; i < ts.bins.size();) {
      std::size_t j = i;
      ts.group.clear();
      while (j < ts.bins.size() && ts.bins[j].first == ts.bins[i].first) ts.group.push_back(ts.bins[j++].second);
      i = j;
      settle(ts.group, frame, true);
    }
    ts.group.clear();
  }
  flush();
}

}  // namespace

MemoryPlan plan_memory(std::uint64_t total) {
  MemoryPlan m;
  m.total = total;
  const double t = static_cast<double>(total);
  // The ingest runs alone; the sampling phase holds the index, up to four chunk buffers
  // (triangles read ahead, samples computed, samples being written) and the stores that
  // stayed in memory; --verify adds Embree over a piece of the other mesh at the end.
  m.ingest = static_cast<std::size_t>(0.60 * t);
  m.store_in_memory = static_cast<std::size_t>(0.12 * t);
  m.index = static_cast<std::size_t>(0.45 * t);
  m.chunk = static_cast<std::size_t>(0.05 * t);
  m.verify = static_cast<std::size_t>(0.30 * t);
  return m;
}

std::vector<ChunkRange> plan_chunks(const TriangleStore& pivot, const SamplingParams& sp, std::size_t chunk_bytes,
                                    bool keep_samples, const Control& ctl) {
  std::vector<ChunkRange> plan;
  const std::uint64_t n = pivot.size();
  const std::size_t read_block = 1 << 16;
  std::vector<StoredTriangle> tris;
  ChunkRange cur;
  std::uint64_t bytes = 0;
  const std::uint64_t max_faces = std::uint64_t(1) << 22;
  for (std::uint64_t first = 0; first < n; first += read_block) {
    std::size_t k = static_cast<std::size_t>(std::min<std::uint64_t>(read_block, n - first));
    pivot.read(first, k, tris);
    for (std::size_t i = 0; i < k; ++i) {
      std::uint64_t s = max_samples(tris[i].v, sp);
      std::uint64_t b = sizeof(StoredTriangle) + (keep_samples ? kAggregateBytes + s * kSampleBytes : 0);
      if (cur.count > 0 && (bytes + b > chunk_bytes || cur.count >= max_faces)) {
        plan.push_back(cur);
        cur = ChunkRange{first + i, 0, 0};
        bytes = 0;
      }
      if (cur.count == 0) cur.first = first + i;
      ++cur.count;
      cur.max_samples += s;
      bytes += b;
    }
    ctl.check();
  }
  if (cur.count > 0) plan.push_back(cur);
  return plan;
}

namespace {

// --verify: the N samples of smallest priority (a hash of seed, face and sample index, so
// the choice is independent of everything else) are regenerated, located with the grid
// again and with Embree, piece by piece over the other mesh so that Embree never needs
// more than the verify share of the budget.
VerifyResult verify_side(const TriangleStore& pivot, const TriangleStore& other, const NearestIndex& index,
                         const SamplingParams& sp, std::uint64_t n, const CompareOptions& o, int side,
                         const MemoryPlan& plan, const Control& ctl) {
  struct Candidate {
    std::uint64_t priority, face, k;
    Vec3 p;
    bool operator<(const Candidate& c) const {
      if (priority != c.priority) return priority < c.priority;
      if (face != c.face) return face < c.face;
      return k < c.k;
    }
  };
  const CounterRng pick(o.seed, side == 0 ? RngStream::verify_forward : RngStream::verify_backward);
  std::vector<Candidate> heap;  // max-heap of the n best
  std::vector<StoredTriangle> tris;
  std::vector<Sample> samples;
  ctl.begin("verify: choosing samples", pivot.size(), "faces");
  for (std::uint64_t first = 0; first < pivot.size(); first += 1 << 16) {
    std::size_t k = static_cast<std::size_t>(std::min<std::uint64_t>(1 << 16, pivot.size() - first));
    pivot.read(first, k, tris);
    for (const auto& t : tris) {
      samples.clear();
      sample_triangle(t.v, t.face, sp, samples);
      for (std::size_t s = 0; s < samples.size(); ++s) {
        Candidate c{pick.bits(t.face, static_cast<std::uint32_t>(s)), t.face, s, samples[s].p};
        if (heap.size() < n) {
          heap.push_back(c);
          std::push_heap(heap.begin(), heap.end());
        } else if (c < heap.front()) {
          std::pop_heap(heap.begin(), heap.end());
          heap.back() = c;
          std::push_heap(heap.begin(), heap.end());
        }
      }
    }
    ctl.update(first + k);
    ctl.check();
  }
  ctl.end();
  const std::size_t m = heap.size();
  std::vector<double> grid(m), oracle(m, std::numeric_limits<double>::infinity());
  tbb::enumerable_thread_specific<std::unique_ptr<NearestIndex::Scratch>> scratch([&] { return index.make_scratch(); });
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, m, 256), [&](const tbb::blocked_range<std::size_t>& r) {
    auto& s = scratch.local();
    NearestIndex::Hint hint;
    std::uint64_t tested = 0;
    for (std::size_t i = r.begin(); i != r.end(); ++i) grid[i] = index.nearest(heap[i].p, hint, *s, tested).d2;
  });
  // Embree over pieces of the other mesh: about 160 bytes a triangle with its BVH.
  const std::uint64_t piece = std::max<std::uint64_t>(1 << 16, plan.verify / 160);
  ctl.begin("verify: Embree", other.size(), "faces");
  for (std::uint64_t first = 0; first < other.size(); first += piece) {
    std::size_t k = static_cast<std::size_t>(std::min<std::uint64_t>(piece, other.size() - first));
    other.read(first, k, tris);
    EmbreeIndex embree(tris);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, m, 256), [&](const tbb::blocked_range<std::size_t>& r) {
      for (std::size_t i = r.begin(); i != r.end(); ++i) oracle[i] = std::min(oracle[i], embree.nearest(heap[i].p).d2);
    });
    ctl.update(first + k);
    ctl.check();
  }
  ctl.end();
  VerifyResult v;
  v.samples = m;
  for (std::size_t i = 0; i < m; ++i) v.max_abs_diff = std::max(v.max_abs_diff, std::fabs(std::sqrt(grid[i]) - std::sqrt(oracle[i])));
  return v;
}

}  // namespace

SideResult run_side(const TriangleStore& pivot, const TriangleStore& other, const SideSpec& spec,
                    const CompareOptions& o, const MemoryPlan& plan, TempDir& scratch, const Control& ctl,
                    ChunkSink* sink) {
  SideResult res;
  res.h = spec.h;
  res.step = spec.diagonal > 0 ? 100.0 * spec.h / spec.diagonal : 0.0;
  const auto t0 = Clock::now();
  const char* what = spec.side == 0 ? "forward" : "backward";

  ctl.begin(std::string(what) + ": building the index", 0, "faces");
  std::unique_ptr<NearestIndex> index = make_index(other, o.cell_factor, plan.index, scratch, ctl);
  ctl.end();
  malloc_trim(0);  // the build's temporaries
  res.index_seconds = since(t0);
  res.cell_size = index->cell_size();
  res.bricks = index->parts();

  SamplingParams sp;
  sp.h = spec.h;
  sp.montecarlo = o.montecarlo;
  sp.rng = CounterRng(o.seed, spec.side == 0 ? RngStream::sample_forward : RngStream::sample_backward);

  const bool keep = sink != nullptr;
  std::vector<ChunkRange> chunks = plan_chunks(pivot, sp, plan.chunk, keep, ctl);
  if (sink) chunks = sink->plan(spec.side, std::move(chunks));
  res.chunks = chunks.size();
  const std::uint64_t start = sink ? sink->committed(spec.side) : 0;
  SideAccumulator total = sink ? sink->committed_accumulator(spec.side) : SideAccumulator();

  const double uniform = o.montecarlo ? 0.0 : spec.h * spec.h;  // every scan-conversion sample's weight
  total.set_uniform_weight(uniform);
  // The in-memory index, called without virtual dispatch in the sampling loop.
  const auto* memory = dynamic_cast<const MemoryIndex*>(index.get());
  // Sample groups are tiles of about the other mesh's mean edge length (docs/algorithms.md).
  const double tile = index->cell_size() / o.cell_factor;
  tbb::enumerable_thread_specific<ThreadState> tls([&] {
    ThreadState t;
    t.scratch = index->make_scratch();
    t.check = o.check_groups;
    t.acc.set_uniform_weight(uniform);
    return t;
  });

  // Two triangle buffers: one computed on while the next chunk is read into the other.
  // They are reused, so the pages are touched once for the whole side.
  // A pivot in memory without bricks is read block by block by the threads instead: no
  // chunk-sized copy made by one thread while the others wait, and a block's faces stay
  // in the cache from their conversion to their last sample.
  const bool direct = pivot.in_memory() && index->parts() == 1;
  std::vector<StoredTriangle> buffer[2];
  auto read_chunk = [&pivot, &chunks, &buffer](std::uint64_t k) {
    pivot.read(chunks[k].first, static_cast<std::size_t>(chunks[k].count), buffer[k % 2]);
  };
  std::uint64_t expected_faces = 0;
  for (const auto& c : chunks) expected_faces += c.count;
  ctl.begin(std::string(what) + ": sampling " + (spec.side == 0 ? o.mesh_a : o.mesh_b), expected_faces, "faces");
  std::uint64_t faces_done = 0;
  for (std::uint64_t k = 0; k < start; ++k) faces_done += chunks[k].count;

  std::vector<std::pair<std::size_t, std::size_t>> units;  // the blocks of a chunk: face ranges
  std::vector<std::uint32_t> order;                         // the order they are taken in
  std::vector<std::uint64_t> key;
  std::future<void> next;
  // Read ahead (not when the threads read their blocks themselves).
  if (!direct && start < chunks.size()) next = std::async(std::launch::async, read_chunk, start);
  for (std::uint64_t k = start; k < chunks.size(); ++k) {
    if (next.valid()) next.get();
    const std::vector<StoredTriangle>& tris = buffer[k % 2];
    if (!direct && k + 1 < chunks.size()) next = std::async(std::launch::async, read_chunk, k + 1);
    // The work of a chunk in blocks: runs of at most kFacesPerBlock consecutive faces.
    // With bricks, a block also ends where the brick of the faces' centroids changes, and
    // the blocks are taken brick by brick in the index's order, so that each brick is read
    // about once rather than at every return of the pivot's Morton curve (whose seams put
    // far-apart faces next to each other). No result depends on the blocks: the answers
    // are exact, the accumulators exact sums, and the outputs are joined in face order.
    units.clear();
    order.clear();
    if (index->parts() > 1) {
      key.clear();
      for (std::size_t f = 0; f < tris.size(); ++f) {
        const StoredTriangle& t = tris[f];
        const std::uint64_t kf = index->locality((t.v[0] + t.v[1] + t.v[2]) / 3.0);
        if (units.empty() || key.back() != kf || units.back().second - units.back().first >= kFacesPerBlock) {
          units.push_back({f, f});
          key.push_back(kf);
        }
        ++units.back().second;
      }
      for (std::size_t b = 0; b < units.size(); ++b) order.push_back(static_cast<std::uint32_t>(b));
      std::stable_sort(order.begin(), order.end(), [&](std::uint32_t x, std::uint32_t y) { return key[x] < key[y]; });
    } else {
      const std::size_t nf = static_cast<std::size_t>(chunks[k].count);
      for (std::size_t f = 0; f < nf; f += kFacesPerBlock) {
        order.push_back(static_cast<std::uint32_t>(units.size()));
        units.push_back({f, std::min(nf, f + kFacesPerBlock)});
      }
    }
    const std::size_t nblocks = units.size();
    std::vector<BlockOut> blocks(keep ? nblocks : 0);

    auto run_blocks = [&](std::size_t i0, std::size_t i1) {
      ThreadState& ts = tls.local();
      for (std::size_t i = i0; i != i1; ++i) {
        const std::size_t b = order[i];
        BlockOut* out = keep ? &blocks[b] : nullptr;
        std::size_t f0 = units[b].first, f1 = units[b].second;
        const StoredTriangle* faces = tris.data();
        if (direct) {
          pivot.read(chunks[k].first + f0, f1 - f0, ts.block);
          faces = ts.block.data();
          f1 -= f0;
          f0 = 0;
        }
        if (memory) locate_block(*memory, faces, f0, f1, ts, tile, sp, o.sign_from);
        else locate_block(*index, faces, f0, f1, ts, tile, sp, o.sign_from);
        for (std::size_t f = f0; f < f1; ++f) {
          const StoredTriangle& t = faces[f];
          const std::uint32_t s0 = ts.face_begin[f - f0], s1 = ts.face_begin[f - f0 + 1];
          if (s0 == s1) continue;
          double sum = 0, wsum = 0, emax = 0;
          for (std::uint32_t m = s0; m < s1; ++m) {
            const Sample& s = ts.samples[m];
            const double se = ts.error[m];
            ts.acc.add(se, s.weight);
            const double e = std::fabs(se);
            sum += e * s.weight;
            wsum += s.weight;
            emax = std::max(emax, e);
            if (out) {
              out->position.insert(out->position.end(), {static_cast<float>(s.p.x), static_cast<float>(s.p.y), static_cast<float>(s.p.z)});
              out->distance.push_back(se);
              out->face.push_back(t.face);
              out->weight.push_back(s.weight);
              out->raster.insert(out->raster.end(), {s.i, s.j});
              out->bounds.add(s.p);
            }
          }
          if (out) {
            out->agg_face.push_back(t.face);
            out->agg_sum.push_back(sum);
            out->agg_weight.push_back(wsum);
            out->agg_max.push_back(emax);
            out->agg_count.push_back(s1 - s0);
          }
        }
      }
    };
    if (index->parts() > 1) {
      // One front: every thread takes the next few blocks of the order, so that all of
      // them work in the same bricks at a time.
      std::atomic<std::size_t> front{0};
      tbb::parallel_for(0, tbb::this_task_arena::max_concurrency(), [&](int) {
        for (std::size_t i0; (i0 = front.fetch_add(4)) < nblocks;) run_blocks(i0, std::min(nblocks, i0 + 4));
      });
    } else {
      tbb::parallel_for(tbb::blocked_range<std::size_t>(0, nblocks, 1),
                        [&](const tbb::blocked_range<std::size_t>& r) { run_blocks(r.begin(), r.end()); });
    }

    ChunkSamples chunk;
    chunk.side = spec.side;
    chunk.index = k;
    chunk.range = chunks[k];
    chunk.accumulator.set_uniform_weight(uniform);
    for (ThreadState& ts : tls) {
      chunk.accumulator.merge(ts.acc);
      ts.acc = SideAccumulator();
      ts.acc.set_uniform_weight(uniform);
      res.faces_tested += ts.tested;
      ts.tested = 0;
    }
    total.merge(chunk.accumulator);
    if (sink) {
      for (BlockOut& b : blocks) {
        append(chunk.position, b.position);
        append(chunk.distance, b.distance);
        append(chunk.face, b.face);
        append(chunk.weight, b.weight);
        append(chunk.raster, b.raster);
        append(chunk.agg_face, b.agg_face);
        append(chunk.agg_sum, b.agg_sum);
        append(chunk.agg_weight, b.agg_weight);
        append(chunk.agg_max, b.agg_max);
        append(chunk.agg_count, b.agg_count);
        chunk.bounds.add(b.bounds);
      }
      blocks.clear();
      sink->write(std::move(chunk));
    }
    faces_done += chunks[k].count;
    ctl.update(faces_done);
    if (ctl.cancelled()) {
      if (next.valid()) next.wait();
      if (sink) sink->flush();  // what is done is committed before we stop
      throw Interrupted();
    }
  }
  ctl.end();
  if (sink) sink->flush();
  res.seconds = since(t0);
  res.brick_loads = index->loads();
  res.accumulator = total;
  res.stats = total.stats();
  if (o.verify > 0) res.verify = verify_side(pivot, other, *index, sp, o.verify, o, spec.side, plan, ctl);
  return res;
}

}  // namespace metro
