#pragma once
// One side of a comparison: the pivot store sampled chunk by chunk against the other
// mesh's index, with TBB over the faces of a chunk while the next chunk is read.

#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

#include "metro/compare/compare.h"
#include "metro/ingest/ingest.h"
#include "metro/sampling/sample_faces.h"
#include "metro/core/temp_dir.h"

namespace metro {

// How the budget (--memory-limit) is shared (docs/memory.md).
struct MemoryPlan {
  std::uint64_t total = 0;
  std::size_t ingest = 0;           // sorts and buffers of the ingest
  std::size_t store_in_memory = 0;  // a triangle store this small stays in memory
  std::size_t index = 0;            // the non-pivot's grid, or its brick cache
  std::size_t chunk = 0;            // one pivot chunk: triangles and sample buffers
  std::size_t verify = 0;           // Embree over a piece of the other mesh
};
MemoryPlan plan_memory(std::uint64_t total);

struct SideSpec {
  int side = 0;  // 0 forward (A sampled), 1 backward (B sampled)
  double h = 0;
  double diagonal = 0;  // of the pivot
};

// A contiguous range of the pivot store, processed and committed as one.
struct ChunkRange {
  std::uint64_t first = 0, count = 0;
  std::uint64_t max_samples = 0;  // upper bound, for buffer planning
};

// Every sample of a chunk, in store order (faces) and lattice order (within a face).
struct ChunkSamples {
  int side = 0;
  std::uint64_t index = 0;  // chunk number
  ChunkRange range;
  std::vector<float> position;       // 3 per sample
  std::vector<double> distance;      // signed
  std::vector<std::uint64_t> face;
  std::vector<double> weight;
  std::vector<std::int32_t> raster;  // 2 per sample (i, j)
  // Per face of the chunk with samples: id, sum |e| w, sum w, max |e|, count.
  std::vector<std::uint64_t> agg_face;
  std::vector<double> agg_sum, agg_weight, agg_max;
  std::vector<std::uint32_t> agg_count;
  SideAccumulator accumulator;  // this chunk's
  Box3 bounds;                  // of its samples
  std::uint64_t samples() const { return distance.size(); }
};

// Where chunks go once computed (the run file). Called from one thread, in order.
class ChunkSink {
public:
  virtual ~ChunkSink() = default;
  // Chunks already committed by an earlier run (resume): they are skipped, and their
  // accumulators are given back.
  virtual std::uint64_t committed(int side) const = 0;
  virtual SideAccumulator committed_accumulator(int side) const = 0;
  // The plan of a side: the sink may keep the one of an earlier run (resume) and return it.
  virtual std::vector<ChunkRange> plan(int side, std::vector<ChunkRange> proposed) = 0;
  virtual void write(ChunkSamples&& chunk) = 0;
  // Returns once every chunk written so far is committed (or throws what went wrong).
  virtual void flush() {}
};

std::vector<ChunkRange> plan_chunks(const TriangleStore& pivot, const SamplingParams& sp, std::size_t chunk_bytes,
                                    bool keep_samples, const Control& ctl);

SideResult run_side(const TriangleStore& pivot, const TriangleStore& other, const SideSpec& spec,
                    const CompareOptions& options, const MemoryPlan& plan, TempDir& scratch, const Control& ctl,
                    ChunkSink* sink = nullptr);

}  // namespace metro
