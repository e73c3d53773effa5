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

// --max-distance in model units: D% is D% of the side's pivot's bounding-box diagonal.
inline double max_distance_of(double d, bool percent, double diagonal) { return percent ? d / 100.0 * diagonal : d; }

// A side's filter.
inline SampleFilter sample_filter(const CompareOptions& o, double diagonal) {
  SampleFilter f;
  if (o.max_distance) f.max_distance = max_distance_of(*o.max_distance, o.max_distance_percent, diagonal);
  f.boundary = o.ignore_boundary;
  return f;
}

}  // namespace metro
