#pragma once
// The nearest-point engine, part 1: the signed error of a sample, groups of samples settled
// from one range query (settle_group), and the cutting of a block of pivot faces into such
// groups (settle_block). Templates over the index (MemoryIndex or BrickIndex, both final:
// no virtual call per sample) and over what is done with each answer. bin_query.h adds
// the bins settled from the grid's cells, for the index in memory.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "index/engine_state.h"
#include "metro/core/error.h"
#include "metro/core/tolerances.h"

namespace metro {

// Small faces are merged into groups of at most half a tile a side when the bins settle
// them (MemoryIndex), a tile when range queries do (bricks). The bins' groups of fewer
// than kGroupFull samples grow on to kMergeBinsMost tiles: a bin's candidates cost about
// the same for a few samples as for a few tens (dragon -> res3, 1.2 samples a face: 15%
// faster than groups of half a tile, bench_sides).
constexpr std::size_t kGroupFull = 32;
constexpr double kMergeBins = 0.5, kMergeBinsMost = 1.5, kMergeGroups = 1.0;
// A group's first range is the last group's distance plus its diameter, times this
// margin: wide enough nearly always, and proven so when it is (settle_group).
constexpr double kGroupGuessMargin = 1.1;
// Groups with more candidates than this are settled one query per sample.
constexpr std::size_t kGroupMaxCandidates = 128;
// Samples settled together in settle_group's runs (neighbours: a face's lattice, or
// consecutive faces).
constexpr std::size_t kGroupRun = 16;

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
  return s >= 0 || s * s <= kSignZero2 * dot(n, n) * hit.d2 ? e : -e;
}

// make_scratch(check): a grouped answer must be exactly (distance and face) what the
// sample's own query gives. (The test is out of line, the common case inline: no call
// when checks are off.)
template <class Index>
__attribute__((noinline)) void recheck_answer(const Index& index, EngineState& es, const Vec3& p, const NearestHit& best,
                                              const char* what) {
  NearestIndex::Hint fresh;
  std::uint64_t unused = 0;
  const NearestHit ref = index.nearest(p, fresh, *es.scratch, unused);
  if (ref.d2 != best.d2 || ref.face != best.face)
    throw InternalError(std::string("a sample's ") + what + " answer (face " + std::to_string(best.face) +
                           ") differs from its own query's (face " + std::to_string(ref.face) + ")");
}
template <class Index>
inline void check_answer(const Index& index, EngineState& es, const Vec3& p, const NearestHit& best, const char* what) {
  if (es.check) recheck_answer(index, es, p, best, what);
}

// The candidates of a group of centre c and radius r: every face within d0 + 2r of c
// (d0: c's distance to the other mesh), sorted by distance to c, into es.candidates.
// Distances vary smoothly from group to group, so the last group's d0 is tried first: if
// the nearest candidate found proves the range wide enough, one query suffices. False
// when the group is better settled one query per sample (far from the other mesh, or
// too many candidates).
template <class Index>
bool group_candidates(const Index& index, EngineState& es, const Vec3& c, double r, double tile) {
  es.candidates.clear();
  bool complete = false;
  if (es.last_d0 >= 0) {
    const double guess = (es.last_d0 + 2 * r) * kGroupGuessMargin + kRangeFloor2;
    index.within(c, guess * guess, es.candidates, *es.scratch, es.tested);
    double dmin = std::numeric_limits<double>::infinity();
    for (const auto& cand : es.candidates) dmin = std::min(dmin, cand.d);
    complete = (dmin + 2 * r) * kRangeSlack <= guess;
    if (complete) es.last_d0 = dmin;
  }
  if (!complete) {
    const double d0 = std::sqrt(index.nearest(c, es.hint, *es.scratch, es.tested).d2);
    // Far from the other mesh the candidate shell would be wide: query each sample.
    if (!(d0 <= kGroupReachTiles * tile)) {
      es.last_d0 = -1;
      return false;
    }
    es.last_d0 = d0;
    const double R = (d0 + 2 * r) * kRangeSlack + kRangeFloor2;
    es.candidates.clear();
    index.within(c, R * R, es.candidates, *es.scratch, es.tested);
  }
  if (es.candidates.size() > kGroupMaxCandidates) return false;
  std::sort(es.candidates.begin(), es.candidates.end());
  return true;
}

// Each candidate T lies behind the plane through its closest point q to c, normal to
// u = (c - q) / |c - q| (q is the nearest point of a convex set), so for any sample p,
// d(p, T) >= d(c, T) + (p - c) . u: a bound far tighter than d(c, T) - |p - c| when p
// spreads across the surface. Faces whose bound exceeds the best so far are skipped.
// Both bounds are weakened by their rounding error (q's coordinates are rounded at the
// scale M of the coordinates, which tilts u by about eps M / d(c, T)), so that a face
// as near as the best, or nearer by a rounding, is never skipped: ties still go to the
// lowest face id, the same as with one query per sample. Fills es.planes and es.tilt.
inline void group_planes(EngineState& es, const Vec3& c, double M) {
  const double eps = kRoundingEps;
  es.planes.resize(es.candidates.size());
  es.tilt.resize(es.candidates.size());
  for (std::size_t m = 0; m < es.candidates.size(); ++m) {
    const auto& cand = es.candidates[m];
    es.planes[m] = cand.d > 0 ? (c - cand.point) / cand.d : Vec3{};
    es.tilt[m] = cand.d > 0 ? eps * (1 + M / cand.d) : 0.0;
  }
}

// The candidates kept for a run of samples whose p - c lie in `box` (|p - c| <= rr), all
// within U of their nearest face: those whose plane bound over the box does not exceed U
// (over the box, min (p - c) . u is a sum of one term per axis), but `first`, already
// tested. Into es.keep, and their fields as arrays.
inline void keep_for_run(EngineState& es, const Box3& box, double rr, double U, std::uint32_t first) {
  const std::size_t nc = es.candidates.size();
  es.keep.clear();
  for (std::size_t m = 0; m < nc; ++m) {
    const auto& cand = es.candidates[m];
    if (cand.d - rr > U) break;
    if (m == first) continue;
    if (cand.d > 0) {
      const Vec3& u = es.planes[m];
      const double low = (u.x >= 0 ? u.x * box.lo.x : u.x * box.hi.x) + (u.y >= 0 ? u.y * box.lo.y : u.y * box.hi.y) +
                         (u.z >= 0 ? u.z * box.lo.z : u.z * box.hi.z);
      if (cand.d + low - rr * es.tilt[m] > U) continue;
    }
    es.keep.push_back(static_cast<std::uint32_t>(m));
  }
  const std::size_t nk = es.keep.size();
  for (auto* v : {&es.kd, &es.kux, &es.kuy, &es.kuz, &es.kt}) v->resize(nk);
  for (std::size_t q = 0; q < nk; ++q) {
    const std::uint32_t m = es.keep[q];
    es.kd[q] = es.candidates[m].d;
    es.kux[q] = es.planes[m].x;
    es.kuy[q] = es.planes[m].y;
    es.kuz[q] = es.planes[m].z;
    es.kt[q] = es.tilt[m];
  }
}

// Improves `best` of the sample p (pc = p - c) with the kept candidates: one is skipped
// when either lower bound of d(p, T) exceeds the best so far: d(c, T) - |p - c|, or the
// plane bound (read from arrays; for a face through c, u and the tilt are 0 and the bound
// is 0). Returns the candidate that gave the best, `first` if none improved it.
template <class Index>
inline std::uint32_t settle_with_kept(const Index& index, EngineState& es, const Vec3& p, const Vec3& pc, double delta,
                                      double tol, NearestHit& best, std::uint32_t first) {
  std::uint32_t answer = first;
  const std::size_t nk = es.keep.size();
  const double* __restrict kd = es.kd.data();
  const double* __restrict ux = es.kux.data();
  const double* __restrict uy = es.kuy.data();
  const double* __restrict uz = es.kuz.data();
  const double* __restrict kt = es.kt.data();
  double limit = std::sqrt(best.d2) + tol;
  for (std::size_t q = 0; q < nk; ++q) {
    if (kd[q] - delta > limit) continue;
    if (kd[q] + (pc.x * ux[q] + pc.y * uy[q] + pc.z * uz[q]) - delta * kt[q] > limit) continue;
    const std::uint32_t m = es.keep[q];
    const double before = best.d2;
    const std::uint32_t before_face = best.face;
    index.test(p, es.candidates[m], best, *es.scratch);
    ++es.tested;
    if (best.d2 != before || best.face != before_face) {
      limit = std::sqrt(best.d2) + tol;
      answer = m;
    }
  }
  return answer;
}

// Settles the samples `group` of es.samples at once. With c the group's centre and r its
// radius, the nearest face T0 to c at d0 bounds every sample's distance by d0 + r, so only
// faces within d0 + 2r of c can be nearest to any sample of the group
// (d(p, T) >= d(c, T) - |p - c|). Those candidates are found once and sorted by d(c, T);
// each sample tests them in that order, skipping those whose plane bound already exceeds
// its best, until d(c, T) - |p - c| does. Exact: the answer is the same as one query per
// sample, since a face left out is strictly farther than the best.
// The samples are settled in runs of kGroupRun. Pass 1: every sample of the run against
// one candidate, the one that answered the previous run's last sample (at first T0, the
// nearest to c). The largest of those distances, U, bounds every answer of the run: a
// candidate whose plane bound over the run's box exceeds U is nearest to none of them and
// is dropped for the run. Pass 2: each sample of the run against the candidates kept,
// with its own bounds.
template <class Index, class Finish>
void settle_group(const Index& index, EngineState& es, const std::vector<std::uint32_t>& group, double tile,
                  Finish&& finish) {
  auto per_sample = [&]() {
    for (std::uint32_t k : group) finish(k, index.nearest(es.samples[k].p, es.hint, *es.scratch, es.tested));
  };
  if (group.size() == 1) return per_sample();
  Vec3 c;
  for (std::uint32_t k : group) c += es.samples[k].p;
  c = c / static_cast<double>(group.size());
  double r = 0;
  for (std::uint32_t k : group) r = std::max(r, norm2(es.samples[k].p - c));
  r = std::sqrt(r);
  if (!group_candidates(index, es, c, r, tile)) return per_sample();
  const double eps = kRoundingEps;
  const double M = std::max({std::fabs(c.x), std::fabs(c.y), std::fabs(c.z)}) + es.candidates.back().d + r;
  group_planes(es, c, M);
  const std::size_t n = group.size();
  es.hits.resize(n);
  std::uint32_t first = 0;  // the candidate tested first
  for (std::size_t r0 = 0; r0 < n; r0 += kGroupRun) {
    const std::size_t r1 = std::min(n, r0 + kGroupRun);
    Box3 box;  // of p - c over the run
    double U = 0, rr = 0;
    for (std::size_t i = r0; i < r1; ++i) {
      const Vec3 pc = es.samples[group[i]].p - c;
      es.hits[i] = NearestHit();
      index.test(es.samples[group[i]].p, es.candidates[first], es.hits[i], *es.scratch);
      U = std::max(U, es.hits[i].d2);
      box.add(pc);
      rr = std::max(rr, norm2(pc));
    }
    es.tested += r1 - r0;
    rr = std::sqrt(rr);
    U = std::sqrt(U) + eps * (M + r);
    keep_for_run(es, box, rr, U, first);
    std::uint32_t answer = first;  // the candidate that answered the run's last sample
    for (std::size_t i = r0; i < r1; ++i) {
      const std::uint32_t k = group[i];
      const Vec3& p = es.samples[k].p;
      NearestHit& best = es.hits[i];
      answer = first;
      if (!es.keep.empty()) {
        const Vec3 pc = p - c;
        const double delta = norm(pc);
        answer = settle_with_kept(index, es, p, pc, delta, eps * (M + delta), best, first);
      }
      check_answer(index, es, p, best, "group");
      finish(k, best);
    }
    first = answer;
  }
  // The next query that needs the index on its own starts from here.
  es.hint.part = es.hits[n - 1].part;
  es.hint.local = es.hits[n - 1].local;
}

// A large face's samples [s0, s1) in bins of side `tile` in its plane, each a group for
// settle(bin, frame). Scan conversion: the samples are the face's lattice (i, j), row after
// row of j, i increasing along a row. A bin is a block of n x n lattice points (n h about
// the tile), so a band of n rows gives its bins, left to right, without a sort.
template <class Settle>
void settle_lattice_bins(EngineState& es, const Triangle& t, std::uint32_t s0, std::uint32_t s1, double tile, double h,
                         Settle&& settle) {
  const auto n = std::max<std::int32_t>(1, static_cast<std::int32_t>(std::lround(tile / h)));
  const BinFrame frame = bin_frame(face_frame(t), t, ++es.frames);
  const Sample* samples = es.samples;
  for (std::uint32_t k = s0; k < s1;) {
    const std::int32_t band = samples[k].j / n;
    std::uint32_t e = k;
    std::int32_t columns = 0;
    for (; e < s1 && samples[e].j / n == band; ++e) columns = std::max(columns, samples[e].i / n + 1);
    if (es.columns.size() < static_cast<std::size_t>(columns)) es.columns.resize(columns);
    for (std::int32_t b = 0; b < columns; ++b) es.columns[b].clear();
    for (std::uint32_t m = k; m < e; ++m) es.columns[samples[m].i / n].push_back(m);
    for (std::int32_t b = 0; b < columns; ++b)
      if (!es.columns[b].empty()) settle(es.columns[b], frame);
    k = e;
  }
}

// The same for random samples (-r): bins of the face's frame, the samples sorted by bin.
template <class Settle>
void settle_random_bins(EngineState& es, const Triangle& t, std::uint32_t s0, std::uint32_t s1, double tile,
                        Settle&& settle) {
  const FaceFrame fr = face_frame(t);
  const BinFrame frame = bin_frame(fr, t, ++es.frames);
  es.bins.clear();
  for (std::uint32_t k = s0; k < s1; ++k) {
    const Vec3 d = es.samples[k].p - fr.o;
    const auto bu = static_cast<std::uint64_t>(std::max(0.0, std::floor(dot(d, fr.U) / tile)));
    const auto bv = static_cast<std::uint64_t>(std::max(0.0, std::floor(dot(d, fr.V) / tile)));
    es.bins.push_back({(bv << 32) | (bu & 0xffffffffu), k});
  }
  std::sort(es.bins.begin(), es.bins.end());
  for (std::size_t i = 0; i < es.bins.size();) {
    std::size_t j = i;
    es.group.clear();
    while (j < es.bins.size() && es.bins[j].first == es.bins[i].first) es.group.push_back(es.bins[j++].second);
    i = j;
    settle(es.group, frame);
  }
  es.group.clear();
}

// The signed errors of a block's samples, in coherent groups: consecutive faces (the store
// is in Morton order, so they are neighbours) merged while their samples fit in a box of
// side `merge` (`merge_most` while the group has fewer than kGroupFull samples), and
// faces larger than a tile cut into tiles of their lattice. Each group goes to
// settle(group, frame, planar, finish) (the index's: bins, else settle_group), which calls
// finish(k, hit) once for every sample k of it.
template <class Index, class Settle>
void settle_block(const Index& index, EngineState& es, const SampleBlockView& b, SignFrom sign, double tile,
                  double merge, double merge_most, double* error, NearestHit* hits, Settle&& settle) {
  es.samples = b.samples;
  const std::uint32_t* fb = b.face_begin;
  std::uint32_t face = 0;  // of the sample being finished (samples of a group may span faces)
  auto finish = [&](std::uint32_t k, const NearestHit& hit) {
    while (fb[face + 1] <= k) ++face;
    while (fb[face] > k) --face;
    error[k] = signed_error(index, hit, es.hint, *es.scratch, es.samples[k].p, b.normals[face], sign);
    if (hits) hits[k] = hit;
  };
  if (!b.faces && b.starts) {  // points, each with a face near it: one query each
    const std::uint32_t n = fb[b.count];
    for (std::uint32_t k = 0; k < n; ++k) {
      es.hint = b.starts[k];
      finish(k, index.nearest(es.samples[k].p, es.hint, *es.scratch, es.tested));
    }
    return;
  }
  Box3 open;  // the group being formed from small faces
  auto flush = [&]() {
    // Samples of several faces: the world's axes from the first sample, off-plane.
    if (!es.group.empty())
      settle(es.group, BinFrame{es.samples[es.group[0]].p, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, ++es.frames}, false, finish);
    es.group.clear();
    open = Box3();
  };
  for (std::size_t f = 0; f < b.count; ++f) {
    const std::uint32_t s0 = fb[f], s1 = fb[f + 1];
    if (s0 == s1) continue;
    Box3 box;
    for (std::uint32_t k = s0; k < s1; ++k) box.add(es.samples[k].p);
    const Vec3 ext = box.size();
    if (std::max({ext.x, ext.y, ext.z}) <= tile || !b.faces) {  // (a view of points has no faces)
      Box3 merged = open;
      merged.add(box);
      const Vec3 m = merged.size();
      const double side = std::max({m.x, m.y, m.z});
      if (side > merge_most || (side > merge && es.group.size() >= kGroupFull)) flush();
      open.add(box);
      for (std::uint32_t k = s0; k < s1; ++k) es.group.push_back(k);
      continue;
    }
    flush();
    // A large face: bins of side `tile` in its plane, each a group.
    auto bin = [&](const std::vector<std::uint32_t>& g, const BinFrame& fr) { settle(g, fr, true, finish); };
    if (b.lattice) settle_lattice_bins(es, b.faces[f].v, s0, s1, tile, b.h, bin);
    else settle_random_bins(es, b.faces[f].v, s0, s1, tile, bin);
  }
  flush();
}

}  // namespace metro
