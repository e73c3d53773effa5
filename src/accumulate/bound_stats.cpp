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

namespace {
// A count stored as a double (a run file's chunk row, digest-checked): NaN or negative 0,
// beyond 2^64 the largest, never an undefined conversion.
std::uint64_t count(double v) {
  if (!(v > 0)) return 0;
  return v < 1.8e19 ? static_cast<std::uint64_t>(v) : ~std::uint64_t(0);
}
}  // namespace

BoundStats BoundStats::from_state(const double in[kStateWords]) {
  BoundStats b;
  b.points = count(in[0]);
  for (int k = 0; k < 3; ++k) b.max[k] = in[1 + k];
  b.upper = in[4];
  b.refined = count(in[5]);
  b.unfinished = count(in[6]);
  return b;
}

}  // namespace metro
