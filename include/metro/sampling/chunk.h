#pragma once
// Chunks: contiguous ranges of the pivot store, sampled, committed and resumed as one; the
// plan that cuts a store into them within a memory share; what one chunk gives.

#include <cstdint>
#include <limits>
#include <vector>

#include "metro/accumulate/bound_stats.h"
#include "metro/accumulate/side_stats.h"
#include "metro/core/control.h"
#include "metro/core/side.h"
#include "metro/core/vec.h"
#include "metro/ingest/triangle_store.h"
#include "metro/sampling/sample_columns.h"
#include "metro/sampling/sample_faces.h"

namespace metro {

struct ChunkRange {
  std::uint64_t first = 0, count = 0;
  std::uint64_t max_samples = 0;  // upper bound, for buffer planning
};

// The faces smaller than h^2, which get one sample at most (sample_faces.h): their total
// area, and the smallest nonzero face area (h^2 below it gives every face a sample).
struct SmallFaces {
  double area = 0;
  double min_area = 0;  // 0 for a pivot with no face of nonzero area
};

struct ChunkPlan {
  std::vector<ChunkRange> ranges;
  SmallFaces small;
  Box3 box;  // of every corner of the store
};

// The store cut into chunks of at most `chunk_bytes` (the triangles, and with
// `keep_samples` their samples' and faces' rows) and at most `max_faces` faces; on the
// way, the small faces' figures and the store's bounding box.
constexpr std::uint64_t kChunkMaxFaces = std::uint64_t(1) << 22;
// Under mpirun, the most faces of a rank's unit of work: small enough for every rank to
// have several (docs/distributed.md), 1/(8 N) of the pivot's faces, at least 1,024.
inline std::uint64_t rank_chunk_faces(std::uint64_t faces, std::uint64_t ranks) {
  const std::uint64_t f = faces / (8 * ranks);
  return f < 1024 ? 1024 : (f > kChunkMaxFaces ? kChunkMaxFaces : f);
}
ChunkPlan plan_chunks(const TriangleStore& pivot, const SamplingParams& sp, std::size_t chunk_bytes,
                      std::uint64_t max_faces, bool keep_samples,
                      const Control& ctl);

// Every sample of a chunk, in store order (faces) and lattice order (within a face), and
// the aggregates of its faces with samples.
struct ChunkSamples {
  Side side = Side::forward;
  std::uint64_t index = 0;  // chunk number
  ChunkRange range;
  SampleColumns samples;
  FaceColumns faces;
  SideAccumulator accumulator;  // this chunk's
  BoundStats certified;         // its certified bound's figures (with bounds)
  Box3 bounds;                  // of its samples
};

}  // namespace metro
