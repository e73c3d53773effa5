#pragma once
// ChunkSink: where a side's chunks go once computed (the run file, through the pipeline's
// writer thread). Called from one thread, in chunk order.

#include <cstdint>
#include <optional>
#include <vector>

#include "metro/sampling/chunk.h"

namespace metro {

class ChunkSink {
public:
  virtual ~ChunkSink() = default;
  // Chunks already committed by an earlier run (resume): they are skipped, and their
  // accumulators are given back.
  virtual std::uint64_t committed(Side side) const = 0;
  virtual SideAccumulator committed_accumulator(Side side) const = 0;
  virtual BoundStats committed_bounds(Side) const { return {}; }
  // The pivot's vertices, evaluated before the first chunk: stored at once, given back to
  // a resume (none yet: nullopt). A sink that keeps nothing across runs need not.
  virtual std::optional<VertexMaxima> stored_vertices(Side) const { return std::nullopt; }
  virtual void store_vertices(Side, const VertexMaxima&) {}
  // The plan of a side: the sink may keep the one of an earlier run (resume) and return it,
  // or the pieces it cuts the chunks into (under mpirun: pipeline/rank_parts.h). The side
  // settles and writes what it returns; committed() and write() count in it.
  virtual std::vector<ChunkRange> plan(Side side, std::vector<ChunkRange> proposed) = 0;
  virtual void write(ChunkSamples&& chunk) = 0;
  // Returns once every chunk written so far is committed (or throws what went wrong).
  virtual void flush() {}
};

}  // namespace metro
