#pragma once
// compare: what a comparison gives — each side's figures (SideResult) and the whole
// comparison's (CompareResult) — and its report (report.cpp). The comparison itself runs in
// pipeline/run_compare.h; one side in side_runner.h.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "metro/compare/feature_side.h"
#include "metro/compare/compare_options.h"
#include "metro/core/control.h"
#include "metro/ingest/ingest.h"
#include "metro/ingest/mesh_stats.h"
#include "metro/accumulate/side_stats.h"
#include "metro/sampling/chunk.h"

namespace metro {

struct SideResult {
  SideStats stats;
  SideAccumulator accumulator;
  double h = 0;     // lattice spacing, model units
  double step = 0;  // h as % of the pivot's bbox diagonal
  std::uint64_t faces_tested = 0;  // exact point-triangle distances evaluated
  double seconds = 0;              // index build + sampling + queries (file reading aside)
  double index_seconds = 0;
  double cell_size = 0;
  std::uint64_t chunks = 0;
  std::uint64_t chunks_settled = 0;  // by this process (all of them, alone)
  std::uint64_t bricks = 0;        // 1: the index was in memory
  std::uint64_t brick_loads = 0;   // bricks read from disk (0 in memory)
  double vertices_seconds = 0;     // the vertex pass (0 when taken from a run file)
  std::string vertex_path;         // its way: "table", "stream", "sort" or "run file"
  std::uint64_t vertex_window = 0;   // the stream's most open vertices at once
  std::uint64_t vertex_spilled = 0;  // and its records spilled to a sort
  std::optional<VerifyResult> verify;
  std::optional<SmallFaces> small_faces;  // the pivot's faces smaller than h^2
  std::optional<VertexMaxima> vertices;   // the pivot's vertices (in stats' maxima too)
  std::optional<BoundStats> bounds;       // the certified bound (its points in stats' maxima too)
  double bound_tolerance = 0;             // its tolerance, model units
  double max_distance = 0;                // --max-distance in model units (stats.beyond_counted)
  std::optional<FeatureStats> features;   // --feature-edges
  double feature_seconds = 0;
  // Under mpirun with a run file: rank 0's join of the ranks' parts into it (rank_parts.h);
  // -1 otherwise (not in the report).
  double join_seconds = -1;
};

// One process's figures under mpirun (docs/distributed.md; alone, the one process's):
// its seconds, and the bytes it exchanged with the others.
struct RankFigures {
  double seconds = 0, read_seconds = 0, forward_seconds = 0, backward_seconds = 0;
  std::uint64_t chunks = 0;  // the sides' chunks it settled
  std::uint64_t bytes_sent = 0, bytes_received = 0;
  // The same by stage: the sides' sums, the vertices' maxima, the percentiles' passes.
  std::uint64_t sent_by_stage[3] = {0, 0, 0}, received_by_stage[3] = {0, 0, 0};
};

struct CompareResult {
  MeshStats a, b;
  SideResult forward;
  std::optional<SideResult> backward;
  std::optional<double> hausdorff;
  std::optional<double> hausdorff_upper;  // certified (with -s and bounds)
  std::vector<std::string> warnings;
  double seconds = 0;       // the whole run
  double read_seconds = 0;  // ingest of both meshes
  IngestTiming ingest_a, ingest_b;       // their stages
  std::uint64_t scratch_peak_bytes = 0;  // the temporary files' largest total
  std::uint64_t scratch_estimate_bytes = 0;  // what the disk plan expected of it (0: in memory, or a resume)
  std::uint64_t memory_limit = 0;
  unsigned threads = 1;
  std::vector<RankFigures> ranks;  // every process's, in rank order

  std::uint64_t samples() const { return forward.stats.samples + (backward ? backward->stats.samples : 0); }
  std::optional<VerifyResult> verify() const;
};

// The warning of the paper: the bounding-box diagonals differ by more than 10% (empty
// when they do not).
std::vector<std::string> diagonal_warnings(const MeshStats& a, const MeshStats& b);

// For each side whose pivot has more than 1% of its area in faces smaller than h^2 (faces
// that get one sample at most, drawn at random, so that the maximum may miss them): a
// warning naming the step that would give every face a sample.
std::vector<std::string> small_face_warnings(const CompareResult& r);

// hausdorff and hausdorff_upper from the sides (none without a backward side).
void set_hausdorff(CompareResult& r);

// Every warning of a comparison, in the report's order.
std::vector<std::string> compare_warnings(const CompareResult& r);

// The report: SPEC.md's JSON (every fixed key, and more) and the text of Figure 4.
// Without timing, the JSON is the same bits for the same inputs and options, whatever the
// threads, the memory limit or a resume.
std::string report_json(const CompareResult& r, bool with_timing = true);
std::string report_text(const CompareResult& r, Verbosity verbosity);

}  // namespace metro
