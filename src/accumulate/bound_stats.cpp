#include "metro/accumulate/bound_stats.h"

#include <algorithm>
#include <cmath>

#include "metro/accumulate/side_stats.h"

namespace metro {

void BoundStats::add_point(double e) {
  const int k = e > 0 ? SideAccumulator::positive : (e < 0 ? SideAccumulator::negative : SideAccumulator::zero);
  max[k] = std::max(max[k], std::fabs(e));
  ++points;
}

void BoundStats::merge(const BoundStats& o) {
  points += o.points;
  for (int k = 0; k < 3; ++k) max[k] = std::max(max[k], o.max[k]);
  upper = std::max(upper, o.upper);
  refined += o.refined;
  unfinished += o.unfinished;
}

void BoundStats::to_state(double out[kStateWords]) const {
  out[0] = static_cast<double>(points);
  for (int k = 0; k < 3; ++k) out[1 + k] = max[k];
  out[4] = upper;
  out[5] = static_cast<double>(refined);
  out[6] = static_cast<double>(unfinished);
}

BoundStats BoundStats::from_state(const double in[kStateWords]) {
  BoundStats b;
  b.points = static_cast<std::uint64_t>(in[0]);
  for (int k = 0; k < 3; ++k) b.max[k] = in[1 + k];
  b.upper = in[4];
  b.refined = static_cast<std::uint64_t>(in[5]);
  b.unfinished = static_cast<std::uint64_t>(in[6]);
  return b;
}

}  // namespace metro
