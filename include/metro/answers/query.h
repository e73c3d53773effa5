#pragma once
// query: answers from a finished (or, with --partial, an unfinished) run file, without the
// meshes and without recomputing (SPEC.md, "Queries on a run file"). Every query streams
// the file's datasets block by block: memory does not grow with the run.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "metro/core/control.h"
#include "metro/run/run_file.h"
#include "metro/accumulate/side_stats.h"
#include "metro/core/vec.h"

namespace metro {

// `include` (SampleFlag bits): the samples a run with --max-distance or --ignore-boundary
// counted apart that a query takes back (metro query --include beyond,boundary); by
// default (0) a query answers over the samples of the run's figures. A run that counted
// none apart has no flags: every sample is in.

// The run's state for a query: throws MismatchError (exit 4) for an unfinished run unless
// `partial`, UsageError (exit 1) for a side the run does not have.
RunSummary query_summary(const RunFile& run, Side side, bool partial);

// N bins over [0, top] of |e| (top: max_error, else the side's max), or over
// [-top, top] of the signed error; a value beyond the range counts in the end bin, so
// that the counts add up to the samples.
struct HistogramBin {
  double lower, upper;
  std::uint64_t samples;
  double area;  // exact sum of the samples' weights
};
struct HistogramResult {
  Side side = Side::forward;
  bool signed_errors = false;
  double top = 0;
  std::vector<HistogramBin> bins;
  std::uint64_t samples = 0;
  double area = 0;
  std::string to_csv() const;
  std::string to_json() const;
};
HistogramResult query_histogram(const RunFile& run, Side side, unsigned bins, std::optional<double> max_error,
                                bool signed_errors, const Control& ctl = Control(), std::uint8_t include = 0);
// A bar plot of the histogram (area per bin, % of the sampled area), axes, labels, the
// scale and the side named: a PNG of width x height pixels.
void plot_histogram(const HistogramResult& h, const std::string& title, const std::string& png, int width = 900,
                    int height = 540);

// The SIDE statistics of the samples inside the box (lo, hi). A sample's float32
// position is compared with the box rounded outwards to float32; chunks whose bounds miss
// the box are not read.
SideAccumulator query_region(const RunFile& run, Side side, const Vec3& lo, const Vec3& hi, std::uint64_t* chunks_read,
                             const Control& ctl = Control(), std::uint8_t include = 0);

// The samples with |e| > threshold: their count and area, and the sorted ids of their
// faces (kept in `face_ids` up to `max_ids`, all of them counted). With `possible`, the
// faces are those whose certified upper bound exceeds the threshold: every face that may
// have a point above it (UsageError for a run without bounds).
struct AboveResult {
  std::uint64_t samples = 0;
  double area = 0;
  std::uint64_t faces = 0;
  std::vector<std::uint64_t> face_ids;
};
AboveResult query_above(const RunFile& run, Side side, double threshold, bool possible, std::uint64_t max_ids,
                        std::size_t memory, const std::string& tmp_dir, const Control& ctl = Control(),
                        std::uint8_t include = 0);
// Faces of the pivot (sorted ids, such as query_above's face_ids) grouped into connected
// regions: faces that share an edge (two corners at the same coordinates, so that a soup's
// faces join too) are in one region. Each region's face count, area, area-weighted
// centroid, bounding box and largest error (the largest faces/max of its faces: every |e|
// evaluated there), sorted by that, largest first (ties: by the lowest face id). The pivot
// `mesh` is read once; memory is about 200 bytes a face. UsageError for a side not done
// (faces/max is written when it is).
struct ErrorRegion {
  std::uint64_t faces = 0;
  double area = 0;
  Vec3 centroid, lo, hi;
  double max = 0;
  std::uint64_t first_face = 0;  // its lowest face id
};
std::vector<ErrorRegion> query_regions(const RunFile& run, Side side, const std::vector<std::uint64_t>& faces,
                                       const std::string& mesh, std::size_t memory, const std::string& tmp_dir,
                                       const Control& ctl = Control());

// Writes those faces of the pivot `mesh` as a PLY (all the pivot's vertices, the selected
// faces).
void write_faces_above(const RunFile& run, Side side, double threshold, bool possible, const std::string& mesh,
                       const std::string& out, std::size_t memory, const std::string& tmp_dir, const Control& ctl = Control(),
                       std::uint8_t include = 0);

}  // namespace metro
