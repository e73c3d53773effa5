#pragma once
// Which samples a side counts apart (--max-distance, --ignore-boundary; docs/cli.md,
// "Partial overlap"): a sample's SampleFlag bits from its signed error and its nearest
// face. A flagged sample keeps its row in the run file and enters no figure: not the
// sums, the maxima, the percentiles nor the histogram; nor does a flagged vertex.

#include <cmath>
#include <cstdint>
#include <limits>

#include "metro/compare/compare_options.h"
#include "metro/index/nearest_index.h"
#include "metro/sampling/sample_columns.h"

namespace metro {

struct SampleFilter {
  double max_distance = std::numeric_limits<double>::infinity();  // model units
  bool boundary = false;

  bool active() const { return boundary || max_distance < std::numeric_limits<double>::infinity(); }
  std::uint8_t flags(double e, const NearestHit& hit, const NearestIndex& index, NearestIndex::Scratch& s) const {
    std::uint8_t f = 0;
    if (std::fabs(e) > max_distance) f |= kFlagBeyond;
    if (boundary && index.on_boundary(hit, s)) f |= kFlagOnBoundary;
    return f;
  }
};

// A side's filter: --max-distance D% is D% of that side's pivot's bounding-box diagonal.
inline SampleFilter sample_filter(const CompareOptions& o, double diagonal) {
  SampleFilter f;
  if (o.max_distance) f.max_distance = o.max_distance_percent ? *o.max_distance / 100.0 * diagonal : *o.max_distance;
  f.boundary = o.ignore_boundary;
  return f;
}

}  // namespace metro
