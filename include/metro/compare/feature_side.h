#pragma once
// The feature-edge distance of one side (--feature-edges; the paper's §4, docs/algorithms.md):
// the pivot's feature edges sampled at the side's step h, each sample's distance to the
// nearest feature edge of the other mesh and the angle between the two edges there, and
// the side's figures from them.
//
// Sampling: an edge of length L gets n = max(1, ceil(L / h)) samples, at the middles of n
// equal parts, each of weight L / n, so that the weights add up to the features' length.
// A sample is matched when the other mesh has feature edges and, with --max-distance, its
// distance is at most that; the figures are the matched samples', weighted, and the
// length of the others is reported as unmatched.

#include <cstdint>
#include <functional>
#include <optional>
#include <vector>

#include "metro/core/control.h"
#include "metro/core/temp_dir.h"
#include "metro/ingest/triangle_store.h"

namespace metro {

struct FeatureStats {
  std::uint64_t edges = 0;        // the pivot's feature edges
  std::uint64_t other_edges = 0;  // the other mesh's
  std::uint64_t samples = 0, samples_matched = 0;
  double length = 0;  // of the pivot's feature edges
  double matched_length = 0, unmatched_length = 0;
  // Over the matched samples, weighted; absent when none is.
  std::optional<double> max, mean, rms, mean_angle;  // model units; degrees
  // The figures as the run file keeps them (docs/hdf5.md: /SIDE/feature_edges), and back.
  static constexpr int kWords = 11;
  void to_words(double w[kWords]) const;
  static FeatureStats from_words(const double w[kWords]);
};

// A block of the side's samples, in the order of the pivot's edges (feature_edges.h) and
// along each edge from its first end: what the run file's /SIDE/feature_samples hold.
struct FeatureRows {
  std::vector<float> position;  // 3 a sample
  std::vector<double> distance, angle, weight;
  std::size_t size() const { return distance.size(); }
};

struct FeatureParams {
  double h = 0;
  double crease_angle = 30;
  std::optional<double> max_distance;  // model units
  std::size_t sort_memory = 0;         // the edges' sorts
  std::size_t index_memory = 0;        // the other mesh's edges in their index
  // Files keeping each mesh's edges once they have been found ("": none): a side finds
  // the edges there that the side before found (with -s, each mesh is the pivot of one
  // side and measured against in the other), and writes them there for the next.
  std::string pivot_cache, other_cache;
};

// The other mesh's edges are indexed whole when the index fits index_memory; else the
// pivot's samples go to a file and are located against one part of the edges at a time
// that fits it, a pass each: the same rows and figures. Throws Interrupted on Control's
// cancel flag, IoError (temporary files).
FeatureStats feature_side(const TriangleStore& pivot, const TriangleStore& other, const FeatureParams& params,
                          TempDir& scratch, const Control& control, const char* what,
                          const std::function<void(const FeatureRows&)>& rows = nullptr);

}  // namespace metro
