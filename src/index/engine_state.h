#pragma once
// The nearest-point engine's per-thread state: the buffers of groups and bins, the caches of
// the faces' plane bounds, and what carries over from one group to the next (the hint, the
// last distances). Part of each index's Scratch; never shared between threads.

#include <cstdint>
#include <limits>
#include <memory>
#include <utility>
#include <vector>

#include "index/plane_bounds.h"
#include "metro/index/nearest_index.h"

namespace metro {

struct EngineState {
  NearestIndex::Scratch* scratch = nullptr;  // the index's Scratch that holds this state
  NearestIndex::Hint hint;
  std::uint64_t tested = 0;  // exact distances evaluated, since the caller last took them
  bool check = false;  // make_scratch(check)
  const Sample* samples = nullptr;  // the block's
  // Grouping scratch.
  std::vector<std::pair<std::uint64_t, std::uint32_t>> bins;
  std::vector<std::uint32_t> group;
  std::vector<std::vector<std::uint32_t>> columns;  // a band's bins (scan conversion)
  // settle_group's.
  std::vector<NearestIndex::Candidate> candidates;
  std::vector<Vec3> planes;  // per candidate: the unit normal u of its plane bound
  std::vector<double> tilt;  // per candidate: the plane bound's error per unit of |p - c|
  std::vector<NearestHit> hits;
  std::vector<std::uint32_t> keep;            // the candidates kept for a run of samples
  std::vector<double> kd, kux, kuy, kuz, kt;  // theirs, as arrays: d(c, T), u, tilt
  double last_d0 = -1;  // the previous group's distance to the other mesh
  // settle_bin's: the samples in the frame, the faces gathered from the cells.
  std::vector<double> fx, fy, fz;
  std::vector<std::uint32_t> gathered;
  // The faces' FacePlanes, computed once per face for the bins in which it comes (a
  // direct-mapped cache).
  static constexpr std::size_t kPlaneCache = 2048;
  std::vector<FacePlanes> plane_cache = std::vector<FacePlanes>(kPlaneCache);
  std::vector<std::uint32_t> plane_tag = std::vector<std::uint32_t>(kPlaneCache, std::numeric_limits<std::uint32_t>::max());
  // A face's planes as affine functions of a frame, computed once for all the bins of a
  // large face (a direct-mapped cache, tagged by face and frame).
  static constexpr std::size_t kAffineCache = 1024;
  std::vector<AffinePlanes> affine_cache = std::vector<AffinePlanes>(kAffineCache);
  std::uint64_t frames = 0;          // frames made so far: their ids
  std::vector<AffinePlanes> affine;  // the bin's candidates', before the sort
  std::vector<double> lb2;           // per candidate, its bound at the sample (squared)
  std::vector<std::pair<std::uint32_t, NearestHit>> late;  // samples not settled by the first reach
  std::vector<std::pair<double, std::uint32_t>> order;     // (squared bound, face)
  BinCandidates bin_set;
  double bin_delta = -1;  // the previous bin's reach: its largest distance, with a margin
};

}  // namespace metro
