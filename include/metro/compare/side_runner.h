#pragma once
// One side of a comparison: the pivot store sampled chunk by chunk against the other
// mesh's index, with TBB over blocks of faces of a chunk while the next chunk is read.
// The steps are named in side_runner.cpp: build the index, plan the chunks (and resume),
// settle a block into columns, gather a chunk, commit it; the loop does read-ahead and
// cancellation only.

#include "metro/accumulate/percentiles.h"
#include "metro/compare/chunk_sink.h"
#include "metro/compare/compare.h"
#include "metro/core/memory_budget.h"
#include "metro/core/temp_dir.h"
#include "metro/ingest/triangle_store.h"

namespace metro {

struct SideSpec {
  Side side = Side::forward;  // forward: A sampled; backward: B sampled
  double h = 0;
  double diagonal = 0;  // of the pivot
  double step = 0;      // -l's value as given (0: none, as with -n)
  // h as % of the diagonal: the step given, else derived from h.
  double step_percent() const { return step > 0 ? step : diagonal > 0 ? 100.0 * h / diagonal : 0.0; }
};

// Throws what the index and the sink throw, Interrupted on Control's cancel flag (after
// the sink has committed what was done).
SideResult run_side(const TriangleStore& pivot, const TriangleStore& other, const SideSpec& spec,
                    const CompareOptions& options, const MemoryPlan& plan, TempDir& scratch, const Control& ctl,
                    ChunkSink* sink = nullptr);

}  // namespace metro
