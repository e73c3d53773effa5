#pragma once
// --verify: a side's samples rechecked with Embree (rtcPointQuery), the oracle.

#include <cstdint>

#include "metro/accumulate/side_stats.h"
#include "metro/core/memory_budget.h"
#include "metro/core/side.h"
#include "metro/index/nearest_index.h"
#include "metro/sampling/sample_faces.h"

namespace metro {

// The n samples of smallest priority (a hash of seed, face and sample index, so the
// choice is independent of everything else) are regenerated, located with the index
// again and with Embree, piece by piece over the other mesh so that Embree never needs
// more than the verify share of the budget.
VerifyResult verify_side(const TriangleStore& pivot, const TriangleStore& other, const NearestIndex& index,
                         const SamplingParams& sp, std::uint64_t n, std::uint64_t seed, Side side, const MemoryPlan& plan,
                         const Control& ctl);

}  // namespace metro
