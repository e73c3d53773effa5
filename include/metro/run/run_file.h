#pragma once
// run_file: the HDF5 run file (-o RUN.h5): every sample of a comparison, committed chunk by
// chunk so that a killed run loses nothing and resumes to the same bits; read back by
// `metro query`. The schema is docs/hdf5.md.
//
// Crash safety. The file is created complete with every object it will ever hold (empty,
// extendable datasets) under a temporary name and renamed into place; from then on it is
// only written in HDF5's SWMR mode, which only appends raw data and keeps the file
// consistent on disk at every instant (metadata is flushed in dependency order). A chunk
// counts once its rows are written, the file flushed, and the commit marker (/run/state)
// moved past it and flushed again; anything beyond the marker is ignored and overwritten
// by the resume. A writer killed in SWMR mode leaves the superblock's "open for writing"
// flags set: reopening clears them (what `h5clear -s --increment` does) after checking the
// signature and checksum of the superblock.
//
// Only this module (run_file.cpp) includes hdf5.h.

#include <algorithm>
#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "metro/accumulate/histogram.h"
#include "metro/core/control.h"
#include "metro/accumulate/percentiles.h"
#include "metro/accumulate/side_stats.h"
#include "metro/compare/feature_side.h"
#include "metro/core/side.h"
#include "metro/ingest/mesh_stats.h"
#include "metro/sampling/chunk.h"
#include "metro/sampling/sample_columns.h"

namespace metro {

// Rows of a run file's datasets read (or sorted) at a time by its readers: what bounds
// their memory, whatever the run's size.
constexpr std::size_t kRunRowBlock = std::size_t(1) << 16;

// visit(first, count) for the rows [0, n) in blocks of kRunRowBlock.
template <class Visit>
void for_each_row_block(std::uint64_t n, Visit&& visit) {
  for (std::uint64_t first = 0; first < n; first += kRunRowBlock)
    visit(first, static_cast<std::size_t>(std::min<std::uint64_t>(kRunRowBlock, n - first)));
}

// What a resumed run must share with the one that made the file: the inputs (path, size,
// modification time) and every option that changes the results.
struct RunIdentity {
  std::string mesh_a, mesh_b;
  std::uint64_t size_a = 0, size_b = 0;
  std::int64_t mtime_a = 0, mtime_b = 0;  // nanoseconds
  double step = 0.1;
  std::uint64_t samples = 0;  // -n, 0 if not given
  bool montecarlo = false, symmetric = false;
  std::uint64_t seed = 0;
  std::string sign_from = "pivot";
  double crease_angle = 30;
  double grid_max_edge = 4;  // how range images were read (ReadOptions)
  std::string transform_a, transform_b;  // the meshes' matrices (Transform::to_string), "" for none
  std::uint64_t verify = 0;
  double bound_tolerance = 0.01;  // --bound-tolerance; -1: --no-bounds
  std::string max_distance;       // --max-distance as given ("0.5", "1%"), "" for none
  bool ignore_boundary = false;   // --ignore-boundary
  bool feature_edges = false;     // --feature-edges: the run file has /SIDE/feature_samples

  // Samples counted apart: the run file has samples/flag and chunks/apart.
  bool filtered() const { return !max_distance.empty() || ignore_boundary; }

  bool bounds() const { return bound_tolerance >= 0; }
  // The first difference between two identities, "" if they match.
  std::string difference(const RunIdentity& o) const;
};

// The finished (or partial) contents of a run file, as queries need them.
struct RunSummary {
  RunIdentity identity;
  std::string command_line;
  std::string version;
  MeshStats a, b;
  bool complete = false;
  bool side_done[2] = {false, false};
  std::uint64_t chunks_committed[2] = {0, 0};
  std::uint64_t chunks_planned[2] = {0, 0};
  std::uint64_t samples[2] = {0, 0};
  double h[2] = {0, 0}, step[2] = {0, 0};
  SideAccumulator accumulator[2];
  std::optional<VerifyResult> verify[2];
  std::optional<SmallFaces> small_faces[2];  // absent in run files of metro before 0.2
  // The pivot's vertices, once the side is done; their maxima are in `accumulator` too.
  std::optional<VertexMaxima> vertices[2];
  // The certified bound's figures (with bounds), the committed chunks'; once the side is
  // done, its points' maxima are in `accumulator` too.
  std::optional<BoundStats> bounds[2];
  // The side's default percentiles (labelled), once it is done; empty in run files of
  // metro before 0.3.
  LabelledPercentiles percentiles[2];
  // With --feature-edges, once the side is done.
  std::optional<FeatureStats> features[2];
};

class RunFile {
public:
  ~RunFile();
  RunFile(const RunFile&) = delete;
  RunFile& operator=(const RunFile&) = delete;

  // A new run file at `path` (replacing any), holding the identity, the meshes' statistics
  // and every (empty) dataset. Opened for writing in SWMR mode. Throws IoError.
  // h and step: each side's lattice spacing (model units) and step (% of its diagonal).
  // `compress` false: the samples' and chunk rows' datasets unfiltered (a rank's part under
  // mpirun, read once by rank 0: rank_parts.h).
  static std::unique_ptr<RunFile> create(const std::string& path, const RunIdentity& id, const std::string& command_line,
                                         const MeshStats& a, const MeshStats& b, const double h[2], const double step[2],
                                         bool compress = true);
  // An existing run file, for --resume: MismatchError when it is not a run file (or another
  // run's); ParseError when it is not HDF5 at all.
  static std::unique_ptr<RunFile> resume(const std::string& path, const RunIdentity& id);
  // An existing run file, read-only (queries). ParseError when it is not a run file.
  static std::unique_ptr<RunFile> open_read(const std::string& path);

  const std::string& path() const { return path_; }
  RunSummary summary() const;

  // ---- writing (the sink of side_runner; one thread) ----
  std::uint64_t committed(Side side) const;
  // The sums and bound figures of the first `chunks` committed chunks (all by default).
  SideAccumulator committed_accumulator(Side side, std::uint64_t chunks = ~std::uint64_t(0)) const;
  BoundStats committed_bounds(Side side, std::uint64_t chunks = ~std::uint64_t(0)) const;
  // The chunks of the side's plan, 0 if it has none yet.
  std::uint64_t planned(Side side) const;
  // The pivot's vertices, written as soon as they are evaluated (before the chunks), and
  // read back by a resume (nullopt: not yet).
  void store_vertices(Side side, const VertexMaxima& v);
  std::optional<VertexMaxima> stored_vertices(Side side) const;
  // The chunk plan: the stored one if the side was planned before, else `proposed`,
  // stored.
  std::vector<ChunkRange> plan(Side side, std::vector<ChunkRange> proposed);
  // --feature-edges: a block of the side's feature samples at row `first` (after its
  // chunks; a resume writes them again from 0, the same rows), then their figures, which
  // mark them written (nullopt: not yet).
  void write_feature_rows(Side side, std::uint64_t first, const FeatureRows& rows);
  void store_features(Side side, const FeatureStats& f);
  std::optional<FeatureStats> stored_features(Side side) const;
  // Appends a chunk and commits it.
  void commit(ChunkSamples&& chunk);
  // After a side's last chunk: the per-face aggregates in face order (an external sort of
  // the chunks' rows within `memory` bytes), the histogram, the percentiles, the verify
  // result and the small faces' figures (the vertices were stored before the chunks:
  // store_vertices); marks the side done. Returns the side's default percentiles. Its
  // three passes are phases of `ctl`'s progress (never cancelled: the finish is short
  // against the side, and a resume would do it again).
  LabelledPercentiles finish_side(Side side, const std::optional<VerifyResult>& verify,
                                  const std::optional<SmallFaces>& small, std::size_t memory, const std::string& tmp_dir,
                                  const Control& ctl = Control());
  // Marks the run complete and stores the report (JSON without timing).
  void finish(const std::string& report_json);
  bool side_done(Side side) const;
  bool complete() const;

  // ---- reading (queries) ----
  std::uint64_t samples(Side side) const;  // committed
  // Samples [first, first + n) of a side, the columns `what` (the others are left as they are).
  void read_samples(Side side, std::uint64_t first, std::size_t n, SampleColumns& out, ColumnSet what) const;
  struct ChunkInfo {
    std::uint64_t first_sample, samples;
    std::array<double, 6> bounds;  // lo xyz, hi xyz of the chunk's samples
  };
  std::vector<ChunkInfo> chunks(Side side) const;
  SideAccumulator chunk_accumulator(Side side, std::uint64_t chunk) const;
  // Per-face aggregates (face order) [first, first + n): sum |e| w, sum w, max |e|, count.
  void read_faces(Side side, std::uint64_t first, std::size_t n, std::vector<double>& sum, std::vector<double>& weight,
                  std::vector<double>& max, std::vector<std::uint32_t>& count) const;
  // Per-face certified upper bounds (face order) [first, first + n); false (nothing read)
  // for a run without bounds.
  bool read_face_upper(Side side, std::uint64_t first, std::size_t n, std::vector<double>& upper) const;
  Histogram histogram(Side side) const;
  // Exact percentiles of |e| over the committed samples (percentiles.h), reading them in
  // passes within `memory` bytes.
  std::vector<double> percentiles(Side side, const std::vector<PercentileSpec>& ps, std::size_t memory) const;
  // Committed chunk k as its commit was given it (its data checked against its digest; its
  // range not kept: the plan's): what a run under mpirun joins its ranks' parts with
  // (docs/distributed.md, "The run file").
  ChunkSamples read_chunk(Side side, std::uint64_t k) const;
  // The per-face rows of the committed chunks (chunk order, before finish_side sorts them).
  std::uint64_t chunk_face_rows(Side side) const;
  void read_chunk_faces(Side side, std::uint64_t first, std::size_t n, std::vector<std::uint64_t>& face,
                        std::vector<double>& sum, std::vector<double>& weight, std::vector<double>& max,
                        std::vector<std::uint32_t>& count, std::vector<double>& upper) const;

  struct Impl;

private:
  explicit RunFile(std::string path);
  std::string path_;
  std::unique_ptr<Impl> impl_;
};

// One writer a run file: a POSIX write lock on `lock_path` (in the run's temporary
// directory, RUN.h5.tmp/lock), held while the object lives, released by the kernel if the
// process dies. A second writer gets IoError (exit 3) at once, naming the holder's pid;
// readers (metro query) take no lock.
class RunLock {
public:
  RunLock(const std::string& lock_path, const std::string& run_path);
  ~RunLock();
  RunLock(const RunLock&) = delete;
  RunLock& operator=(const RunLock&) = delete;

private:
  int fd_ = -1;
  std::string path_;
};

// Clears the superblock's file-consistency flags that an HDF5 writer killed in SWMR mode
// leaves set, and moves its end-of-allocation address to the end of the file, so that the
// file opens for writing again (h5clear -s --increment); a file shorter than that address
// (its writer stopped by a full disk) is extended with zeros to it. Returns false if the file is not
// an HDF5 file with a version 2 or 3 superblock. Throws IoError on I/O failure.
bool clear_hdf5_status_flags(const std::string& path);

// HDF5's superblock checksum: Bob Jenkins' lookup3 hashlittle() with initval 0.
std::uint32_t jenkins_lookup3(const void* data, std::size_t length, std::uint32_t initval = 0);

}  // namespace metro
