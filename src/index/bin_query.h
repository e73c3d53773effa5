#pragma once
// The nearest-point engine, part 2: bins of samples settled from the grid's own cells with
// plane bounds (plane_bounds.h), for the index in memory. Part 1 is group_query.h.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "index/group_query.h"
#include "index/memory_index.h"
#include "index/plane_bounds.h"

namespace metro {

// A bin's reach is the previous bin's largest distance x kBinMargin + kBinSlack x tile.
constexpr double kBinMargin = 1.1, kBinSlack = 0.02;
// A bin whose reach spans more cells than this is left to settle_group.
constexpr double kBinMaxCells = 64;

// The candidates for samples in `wbox` (world) and `fbox` (frame): the faces gathered from
// the cells within `reach` of wbox whose bound over fbox is at most reach, in increasing
// order of it, into es.bin_set. False if the reach spans too many cells.
// (bin_query.cpp)
template <bool planar>
bool bin_candidates(const MemoryIndex& index, EngineState& es, const BinFrame& fr, const Box3& wbox, const Box3& fbox,
                    double reach, double tol);

// Improves `best` of sample i of the bin (at p) with the candidates; `skip` is a face already tested. A
// sample with no best yet tests first the candidate of least bound at it: the bound is
// exact where the nearest point is inside a face or on an edge, so that is nearly always
// the answer.
template <bool planar>
inline void settle_in_bin(const MemoryIndex& index, EngineState& es, const Vec3& p, std::size_t i, NearestHit& best,
                          std::uint32_t skip, double tol) {
  constexpr int nf = planar ? 3 : 4;
  const BinCandidates& cs = es.bin_set;
  const double* __restrict bl = cs.bl.data();
  const std::uint32_t* __restrict bloc = cs.loc.data();
  const std::size_t nc = cs.n;
  // Every candidate's bound at p at once (vectorised), then the candidates in order.
  const std::size_t least = bounds_at<nf>(cs.soa.data(), cs.blocks, es.fx[i], es.fy[i], es.fz[i], es.lb2.data());
  const double* __restrict lb2 = es.lb2.data();
  bool first = false;
  if (!best.found() && least < nc) {
    index.test(p, bloc[least], best);
    ++es.tested;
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
    ++es.tested;
    if (best.d2 != before || best.face != before_face) {
      limit = std::sqrt(best.d2) + tol;
      l2 = limit * limit;
    }
  }
}

// The late samples: the reach doubles (up to the largest of their bests, which bounds
// every answer) until each is proven; a reach too wide for the cells, or far from the
// other mesh, leaves the rest to their own queries.
// dmax2 grows to the largest squared distance settled.
template <bool planar, class Finish>
void settle_late(const MemoryIndex& index, EngineState& es, const std::vector<std::uint32_t>& bin, const BinFrame& fr,
                 double delta, double tile, double tol, double& dmax2, Finish&& finish) {
  for (double reach = delta; !es.late.empty();) {
    Box3 wl, fl;
    double worst = 0;
    for (const auto& [i, best] : es.late) {
      wl.add(es.samples[bin[i]].p);
      fl.add(Vec3{es.fx[i], es.fy[i], es.fz[i]});
      worst = std::max(worst, std::sqrt(best.d2));
    }
    reach = std::min(2 * reach, worst * kRangeSlack);
    const bool ok = reach <= kGroupReachTiles * tile && bin_candidates<planar>(index, es, fr, wl, fl, reach, tol);
    std::size_t kept = 0;
    for (auto& [i, best] : es.late) {
      if (ok) {
        settle_in_bin<planar>(index, es, es.samples[bin[i]].p, i, best, best.local, tol);
        if (!(std::sqrt(best.d2) <= reach)) {
          es.late[kept++] = {i, best};
          continue;
        }
      } else {
        NearestIndex::Hint h;
        h.part = 0;
        h.local = best.local;
        best = index.nearest(es.samples[bin[i]].p, h, *es.scratch, es.tested);
      }
      check_answer(index, es, es.samples[bin[i]].p, best, "bin");
      dmax2 = std::max(dmax2, best.d2);
      finish(bin[i], best);
    }
    es.late.resize(kept);
  }
}

// Settles the samples `bin` with the grid's own cells: a block of one large face's lattice
// (`planar`: the frame is the face's, the samples on its plane) or the samples of a few
// small neighbouring faces (the world's axes). The faces touching the cells within a reach
// delta of the bin's box are gathered once: every face within delta of a sample is among
// them. Each keeps, as affine functions of the frame, the planes of plane_bounds.h's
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
bool settle_bin(const MemoryIndex& index, EngineState& es, const std::vector<std::uint32_t>& bin, const BinFrame& fr,
                double tile, Finish&& finish) {
  const std::size_t n = bin.size();
  es.fx.resize(n);
  es.fy.resize(n);
  es.fz.resize(n);
  Box3 world, local;
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3& p = es.samples[bin[i]].p;
    const Vec3 w = p - fr.o;
    const Vec3 f{dot(w, fr.U), dot(w, fr.V), dot(w, fr.N)};
    es.fx[i] = f.x;
    es.fy[i] = f.y;
    es.fz[i] = f.z;
    world.add(p);
    local.add(f);
  }
  double delta = es.bin_delta;
  if (!(delta >= 0)) {
    // d(p) <= d(c) + |p - c| for every sample p.
    const Vec3 c = world.center();
    const double d0 = std::sqrt(index.nearest(c, es.hint, *es.scratch, es.tested).d2);
    delta = (d0 + 0.5 * world.diagonal()) * kRangeSlack;
  }
  if (!(delta <= kGroupReachTiles * tile)) {
    es.bin_delta = -1;
    return false;
  }
  // Rounding: coordinates (the samples', the frame's origin, the other mesh's corners) are
  // rounded at the scale M, and every bound is within a few roundings of M of its value.
  const double eps = kRoundingEps;
  const double M = std::max({std::fabs(fr.o.x), std::fabs(fr.o.y), std::fabs(fr.o.z), std::fabs(world.lo.x),
                             std::fabs(world.lo.y), std::fabs(world.lo.z), std::fabs(world.hi.x), std::fabs(world.hi.y),
                             std::fabs(world.hi.z), index.scale()}) +
                   world.diagonal() + kGroupReachTiles * tile;
  // The bounds take the samples on the face's plane (z = 0): their z, rounding noise, is
  // added to the tolerance.
  const double tol = eps * M + (planar ? std::max(std::fabs(local.lo.z), std::fabs(local.hi.z)) : 0.0);

  if (!bin_candidates<planar>(index, es, fr, world, local, delta, tol)) {
    es.bin_delta = -1;
    return false;
  }
  constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();
  std::uint32_t answer = kNone;  // the last sample's, the hint for what follows the bin
  double dmax2 = 0;
  es.late.clear();
  for (std::size_t i = 0; i < n; ++i) {
    NearestHit best;
    settle_in_bin<planar>(index, es, es.samples[bin[i]].p, i, best, kNone, tol);
    answer = best.local;
    if (!(std::sqrt(best.d2) <= delta)) {
      // Not proven by the faces gathered: settled below, with a longer reach.
      es.late.push_back({static_cast<std::uint32_t>(i), best});
      continue;
    }
    check_answer(index, es, es.samples[bin[i]].p, best, "bin");
    dmax2 = std::max(dmax2, best.d2);
    finish(bin[i], best);
  }
  settle_late<planar>(index, es, bin, fr, delta, tile, tol, dmax2, finish);
  es.hint.part = 0;
  es.hint.local = answer;
  es.bin_delta = std::sqrt(dmax2) * kBinMargin + kBinSlack * tile;
  return true;
}

}  // namespace metro
