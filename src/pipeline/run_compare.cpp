#include "metro/pipeline/run_compare.h"

#include <malloc.h>
#include <oneapi/tbb/global_control.h>
#include <oneapi/tbb/info.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <condition_variable>
#include <deque>
#include <exception>
#include <fstream>
#include <mutex>
#include <optional>
#include <sstream>
#include <thread>
#include <type_traits>

#include "compare/sample_filter.h"
#include "metro/answers/colorize.h"
#include "metro/answers/html_report.h"
#include "metro/core/cluster.h"
#include "metro/core/error.h"
#include "metro/io/mesh_reader.h"
#include "metro/ingest/ingest.h"
#include "metro/pipeline/disk_plan.h"
#include "metro/core/json.h"
#include "metro/core/memory_budget.h"
#include "metro/core/parse_number.h"
#include "metro/run/run_file.h"
#include "metro/core/temp_dir.h"
#include "metro/compare/side_runner.h"
#include "pipeline/rank_parts.h"
#include "pipeline/run_sink.h"
#include "metro/core/timer.h"

namespace metro {

namespace {

std::string command_line(const CompareOptions& o) {
  std::string c = "metro";
  for (const auto& a : o.argv) c += " " + a;
  return c;
}

// An ingest whose store went to disk leaves a manifest beside it; a resume that finds one
// for the same input file reuses the store instead of reading the mesh again.
// The store's order frame is a line of its own ("store_frame", six shortest round-trip
// numbers), after the head that a reuse compares.
std::string manifest_text(const std::string& input, const MeshStats& stats, bool float_coords,
                          const std::optional<Box3>& frame) {
  struct stat st {};
  ::stat(input.c_str(), &st);
  std::ostringstream o;
  // store_format 2: the file's records without their Morton key (0.6.4); a cache of
  // another format, with no such line, is ingested again.
  o << "input_size " << st.st_size << "\ninput_mtime " << st.st_mtim.tv_sec << "." << st.st_mtim.tv_nsec
    << "\nstore_format 2\nstore_float " << (float_coords ? 1 : 0) << "\n";
  if (frame && !frame->empty()) {
    o << "store_frame";
    for (const Vec3* c : {&frame->lo, &frame->hi})
      for (int a = 0; a < 3; ++a) o << " " << format_double((*c)[a]);
    o << "\n";
  }
  return o.str() + stats.serialize();
}

// The frame of a manifest's "store_frame" line, if it has a whole one.
std::optional<Box3> manifest_frame(const std::string& text) {
  const std::size_t at = text.find("\nstore_frame ");
  if (at == std::string::npos) return std::nullopt;
  std::istringstream line(text.substr(at + 13, text.find('\n', at + 1) - at - 13));
  Box3 b;
  for (Vec3* c : {&b.lo, &b.hi})
    for (int a = 0; a < 3; ++a) {
      std::string w;
      if (!(line >> w) || !parse_double(w, (*c)[a])) return std::nullopt;
    }
  return b;
}

IngestResult ingest_cached(const std::string& input, const IngestOptions& base, const std::string& dir,
                           const std::string& tag, TempDir& scratch, const Control& ctl) {
  IngestOptions io = base;
  if (!dir.empty()) {
    const std::string store = dir + "/" + tag + ".store", manifest = dir + "/" + tag + ".manifest";
    if (file_exists(store) && file_exists(manifest)) {
      std::ifstream in(manifest);
      std::stringstream text;
      text << in.rdbuf();
      const std::string t = text.str();
      const std::string head = t.substr(0, t.find("store_float"));
      const MeshStats probe = MeshStats::deserialize(t);
      if (manifest_text(input, probe, false, std::nullopt).substr(0, head.size()) == head &&
          head.find("\nstore_format 2\n") != std::string::npos && probe.crease_angle == base.crease_angle) {
        IngestResult r;
        r.stats = probe;
        r.store = open_store(store, t.find("store_float 1") != std::string::npos, manifest_frame(t));
        if (r.store->size() == r.stats.faces) return r;
      }
    }
    io.store_path = store;
  }
  IngestResult r = ingest_mesh(input, io, scratch, ctl);
  if (!dir.empty() && !r.store->in_memory()) {
    const std::string manifest = dir + "/" + tag + ".manifest", part = manifest + ".part";
    std::ofstream(part) << manifest_text(input, r.stats, r.store->float_coords(), r.store->order_frame());
    rename_file(part, manifest);
  }
  return r;
}

}  // namespace

RunIdentity identity_of(const CompareOptions& o) {
  RunIdentity id;
  // Absolute: the run file's queries (colorize, textures) find the meshes from anywhere.
  id.mesh_a = absolute_path(o.mesh_a);
  id.mesh_b = absolute_path(o.mesh_b);
  struct stat st {};
  if (::stat(o.mesh_a.c_str(), &st) == 0) {
    id.size_a = static_cast<std::uint64_t>(st.st_size);
    id.mtime_a = static_cast<std::int64_t>(st.st_mtim.tv_sec) * 1000000000 + st.st_mtim.tv_nsec;
  }
  if (::stat(o.mesh_b.c_str(), &st) == 0) {
    id.size_b = static_cast<std::uint64_t>(st.st_size);
    id.mtime_b = static_cast<std::int64_t>(st.st_mtim.tv_sec) * 1000000000 + st.st_mtim.tv_nsec;
  }
  id.step = o.samples ? 0.0 : o.step;
  id.samples = o.samples ? *o.samples : 0;
  id.montecarlo = o.montecarlo;
  id.symmetric = o.symmetric;
  id.seed = o.seed;
  id.sign_from = o.sign_from == SignFrom::pivot ? "pivot" : "reference";
  id.crease_angle = o.crease_angle;
  id.grid_max_edge = o.grid_max_edge;
  id.transform_a = o.transform_a ? o.transform_a->to_string() : "";
  id.transform_b = o.transform_b ? o.transform_b->to_string() : "";
  id.verify = o.verify;
  id.bound_tolerance = o.bounds ? o.bound_tolerance : -1.0;
  if (o.max_distance) {
    char b[40];
    std::snprintf(b, sizeof b, "%.17g%s", *o.max_distance, o.max_distance_percent ? "%" : "");
    id.max_distance = b;
  }
  id.ignore_boundary = o.ignore_boundary;
  id.feature_edges = o.feature_edges;
  return id;
}

namespace {

// A done side of a run file, as run_side would have given it (no timing).
SideResult side_result_of(const RunSummary& run, std::size_t s) {
  SideResult x;
  x.accumulator = run.accumulator[s];
  x.stats = run.accumulator[s].stats();
  x.h = run.h[s];
  x.step = run.step[s];
  x.verify = run.verify[s];
  x.small_faces = run.small_faces[s];
  x.vertices = run.vertices[s];
  if (x.vertices) x.stats.vertices_evaluated = x.vertices->evaluated;
  x.stats.beyond_counted = !run.identity.max_distance.empty();
  if (x.stats.beyond_counted) {
    const std::string& d = run.identity.max_distance;  // as run_identity wrote it
    x.max_distance = max_distance_of(std::strtod(d.c_str(), nullptr), d.back() == '%',
                                     (s == 0 ? run.a : run.b).bbox_diagonal);
  }
  x.stats.boundary_counted = run.identity.ignore_boundary;
  x.stats.percentiles = run.percentiles[s];
  x.features = run.features[s];
  x.bounds = run.bounds[s];
  if (x.bounds) {
    x.stats.upper = x.bounds->upper;
    x.bound_tolerance = run.identity.bound_tolerance / 100.0 * (s == 0 ? run.a : run.b).bbox_diagonal;
  }
  return x;
}

}  // namespace

// The 16 numbers of a run file's transform ("" for none).
std::vector<double> transform_numbers(const std::string& text) {
  if (text.empty()) return {};
  const Transform t = Transform::parse(text, "the run file's transform");
  return std::vector<double>(t.m.begin(), t.m.end());
}

CompareResult result_of(const RunSummary& run) {
  CompareResult r;
  r.a = run.a;
  r.b = run.b;
  r.a.transform = transform_numbers(run.identity.transform_a);
  r.b.transform = transform_numbers(run.identity.transform_b);
  r.forward = side_result_of(run, 0);
  if (run.identity.symmetric) r.backward = side_result_of(run, 1);
  set_hausdorff(r);
  r.warnings = compare_warnings(r);
  return r;
}

double lattice_spacing(const MeshStats& pivot, const CompareOptions& o, const std::string& name) {
  if (pivot.faces == 0) throw InputError(name + ": no faces (a point cloud?): there is no surface to sample");
  if (!(pivot.area > 0)) throw InputError(name + ": every face has zero area: there is no surface to sample");
  if (o.samples) return std::sqrt(pivot.area / static_cast<double>(*o.samples));
  if (!(pivot.bbox_diagonal > 0)) throw InputError(name + ": the bounding box has zero diagonal");
  const double h = o.step / 100.0 * pivot.bbox_diagonal;
  // A step whose square exceeds a tenth of the area would give fewer than 10 samples
  // (perhaps none): never a result. (A vertex far from the others makes the diagonal, and
  // so the default step, large.)
  if (10 * h * h > pivot.area) {
    char msg[512];
    std::snprintf(msg, sizeof msg,
                  ": the step h = %.4g (%.4g%% of the diagonal %.4g) is larger than the mesh (area %.4g: %.2g samples "
                  "expected, at least 10 needed); a vertex far from the others? Give -n SAMPLES (e.g. -n 1000000) "
                  "or a smaller -l",
                  h, o.step, pivot.bbox_diagonal, pivot.area, pivot.area / (h * h));
    throw InputError(name + msg);
  }
  return h;
}

// An output path that the run could not write once its work is done: a directory, or in a
// directory that is missing or not writable. IoError (exit 3) before any reading.
void check_output(const std::string& path, const char* what) {
  if (path.empty() || path == "-") return;
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode))
    throw IoError(path + ": " + what + " names a directory, not a file");
  const std::size_t slash = path.find_last_of('/');
  const std::string dir = slash == std::string::npos ? "." : (slash == 0 ? "/" : path.substr(0, slash));
  if (::stat(dir.c_str(), &st) != 0 || !S_ISDIR(st.st_mode))
    throw IoError(path + ": " + what + ": the directory " + dir + " does not exist");
  if (::access(dir.c_str(), W_OK) != 0) throw IoError(path + ": " + what + ": the directory " + dir + " is not writable");
}

namespace {

void check_outputs(const CompareOptions& o) {
  if (Cluster::many() && o.output.empty()) {
    // The visual outputs come from a run file; without -o one process would make it in
    // its private scratch, which the other ranks' hosts may not see (docs/distributed.md).
    const char* what = o.text_only                           ? nullptr
                       : !o.html.empty()                     ? "--html"
                       : !o.color.empty()                    ? "--color"
                       : o.color_mode != ColorMode::vertex   ? "-b or -bs (the coloured meshes)"
                                                             : nullptr;
    if (what)
      throw UsageError(std::string(what) + " under mpirun comes from a run file: give -o RUN.h5 too, on a file "
                       "system that every rank sees");
  }
  check_output(o.output, "-o");
  check_output(o.json, "--json");
  check_output(o.color, "--color");
  check_output(o.html, "--html");
  if (!o.tmp_dir.empty()) {
    struct stat st {};
    if (::stat(o.tmp_dir.c_str(), &st) != 0 || !S_ISDIR(st.st_mode))
      throw IoError(o.tmp_dir + ": --tmp-dir is not an existing directory");
    if (::access(o.tmp_dir.c_str(), W_OK) != 0) throw IoError(o.tmp_dir + ": --tmp-dir is not writable");
  }
}

}  // namespace

namespace {

// One comparison, step by step (run_compare is their sequence). The lock, the kept
// temporary directory and the budget are the job's for its whole life.
class CompareJob {
public:
  CompareJob(const CompareOptions& o, const Control& ctl)
      : o_(o), ctl_(ctl), memory_limit_(o.memory_limit ? o.memory_limit : default_memory_limit()),
        // Under mpirun, the machine's cores shared among its ranks.
        threads_(o.threads ? o.threads
                           : std::max(1u, static_cast<unsigned>(tbb::info::default_concurrency() /
                                                                Cluster::local_size()))),
        parallelism_(tbb::global_control::max_allowed_parallelism, threads_), plan_(plan_memory(memory_limit_)),
        id_(identity_of(o)), ranked_(Cluster::many() && !o.output.empty()), lead_(Cluster::rank() == 0) {
    keep_freed_memory(memory_limit_);
    r_.memory_limit = memory_limit_;
    r_.threads = threads_;
    // Temporary files: beside the run file (kept for a resume until the run completes),
    // else a private directory. The run file's lock lives there, taken before the file is
    // read.
    if (!o.output.empty()) {
      keep_dir_ = (o.tmp_dir.empty() ? o.output : o.tmp_dir + "/" + base_name(o.output)) + ".tmp";
      persistent_ = std::make_unique<TempDir>(keep_dir_);
      // Under mpirun rank 0 alone writes the run file: it holds the lock; every rank keeps
      // its stores and its part of the run in a directory of its own (rank_parts.h).
      if (lead_) lock_ = std::make_unique<RunLock>(keep_dir_ + "/lock", o.output);
      rank_dir_ = keep_dir_;
      if (ranked_) {
        rank_dir_ = rank_dir(keep_dir_, Cluster::rank(), Cluster::size());
        rank_keep_ = std::make_unique<TempDir>(rank_dir_);
      }
    }
  }

  // The work, with the lock held. A run that fails before its run file exists leaves
  // nothing behind (its temporary directory would only confuse: there is nothing to
  // resume); an interrupted one keeps its stores for the resume.
  CompareResult run() {
    try {
      return work();
    } catch (const Interrupted&) {
      throw;
    } catch (...) {
      if (persistent_ && !file_exists(o_.output)) persistent_->set_remove(true);
      throw;
    }
  }

private:
  CompareResult work() {
    std::unique_ptr<RunFile> run;  // (under mpirun, rank 0's alone)
    if (!o_.output.empty() && o_.resume && file_exists(o_.output)) {
      if (lead_) run = RunFile::resume(o_.output, id_);
      if (everyone_sees(run && run->complete()))
        return lead_ ? finished(*run) : finished(*RunFile::open_read(o_.output));
    }
    TempDir scratch(o_.tmp_dir.empty() && !rank_dir_.empty() ? rank_dir_ : o_.tmp_dir, "metro");
    if (!run) {
      // The disk first (a resume has its stores and its plan already).
      const DiskPlan disk = plan_compare_disk(estimate_mesh(o_.mesh_a), estimate_mesh(o_.mesh_b), o_.symmetric, plan_,
                                             o_.feature_edges);
      r_.scratch_estimate_bytes = disk.bytes;
      check_disk(scratch.path(), disk);
    }
    IngestResult a, b;
    ingest_both(scratch, a, b);
    SideSpec spec[2];
    side_specs(spec);
    if (!run && lead_) run = new_run_file(scratch, spec);
    std::unique_ptr<RankParts> parts = ranked_ ? rank_part(run.get(), spec) : nullptr;
    for (int s = 0; s < (o_.symmetric ? 2 : 1); ++s) {
      SideResult res = compare_side(s, s == 0 ? *a.store : *b.store, s == 0 ? *b.store : *a.store, spec[s], run.get(),
                                    parts.get(), scratch);
      (s == 0 ? r_.forward : r_.backward.emplace()) = std::move(res);
      malloc_trim(0);
    }
    set_hausdorff(r_);
    r_.warnings = compare_warnings(r_);
    r_.warnings.insert(r_.warnings.begin(), o_.align_notes.begin(), o_.align_notes.end());
    if (run) {
      run->finish(report_json(r_, false));
      visual_outputs(*run);
    }
    a.store.reset();
    b.store.reset();
    r_.seconds = t0_.seconds();
    r_.scratch_peak_bytes = scratch_peak_bytes();
    r_.ranks = rank_figures();
    parts.reset();
    release_kept();  // complete: nothing left to resume
    return r_;
  }

  // A flag of rank 0's, on every rank (collective under mpirun with a run file).
  bool everyone_sees(bool mine) const {
    return ranked_ ? Cluster::allgather(mine ? "1" : "0")[0] == "1" : mine;
  }

  // The kept directories removed: each rank's own, then (once every rank has removed
  // its own) the run's, by rank 0.
  void release_kept() {
    if (rank_keep_) {
      rank_keep_->set_remove(true);
      rank_keep_.reset();
      Cluster::allgather("");
    }
    if (persistent_ && lead_) persistent_->set_remove(true);
  }

  // This rank's part of the run (under mpirun, with a run file): its part file kept from
  // an earlier run if it can be resumed, else made anew (it only holds what this rank
  // can compute again).
  std::unique_ptr<RankParts> rank_part(RunFile* run, const SideSpec spec[2]) const {
    const std::string path = rank_dir_ + "/part.h5";
    std::unique_ptr<RunFile> part;
    if (o_.resume && file_exists(path)) {
      try {
        part = RunFile::resume(path, id_);
      } catch (const Error&) {
        part.reset();
      }
    }
    if (!part) part = create_run_file(path, spec, false);
    return std::make_unique<RankParts>(run, std::move(part), keep_dir_);
  }

  // Every process's figures, in rank order (collective under mpirun).
  std::vector<RankFigures> rank_figures() const {
    RankFigures f;
    f.seconds = r_.seconds;
    f.read_seconds = r_.read_seconds;
    f.forward_seconds = r_.forward.seconds;
    f.backward_seconds = r_.backward ? r_.backward->seconds : 0.0;
    f.chunks = r_.forward.chunks_settled + (r_.backward ? r_.backward->chunks_settled : 0);
    f.bytes_sent = Cluster::bytes_sent();
    f.bytes_received = Cluster::bytes_received();
    for (Exchange e : {Exchange::sums, Exchange::vertices, Exchange::percentiles}) {
      f.sent_by_stage[static_cast<int>(e)] = Cluster::bytes_sent(e);
      f.received_by_stage[static_cast<int>(e)] = Cluster::bytes_received(e);
    }
    static_assert(std::is_trivially_copyable_v<RankFigures>);
    std::vector<RankFigures> out;
    for (const std::string& b : Cluster::allgather(std::string(reinterpret_cast<const char*>(&f), sizeof f))) {
      if (b.size() != sizeof f) throw InternalError("a rank's figures have the wrong size");
      std::memcpy(&out.emplace_back(), b.data(), sizeof f);
    }
    return out;
  }

  // A resumed run that was already complete: its report, and the visual outputs asked for.
  CompareResult finished(RunFile& run) {
    r_ = result_of(run.summary());
    r_.warnings.insert(r_.warnings.begin(), o_.align_notes.begin(), o_.align_notes.end());
    r_.memory_limit = memory_limit_;
    r_.threads = o_.threads ? o_.threads : r_.threads;
    r_.seconds = t0_.seconds();
    visual_outputs(run);
    r_.scratch_peak_bytes = scratch_peak_bytes();
    r_.ranks = rank_figures();
    release_kept();  // nothing to resume
    return r_;
  }

  // --color (or -b, -bs) and --html, from the run file.
  void visual_outputs(const RunFile& run) const {
    if (!lead_) return;  // (under mpirun, rank 0's work)
    write_visual_outputs(o_, run, plan_.total, ctl_);
    if (o_.html.empty()) return;
    HtmlOptions h;
    h.out = o_.html;
    h.max_error = o_.max_error;
    h.max_faces = o_.html_faces;
    h.memory = plan_.total;
    h.tmp_dir = o_.tmp_dir;
    write_html_report(run, report_json(r_, false), h, ctl_);
  }

  // Both meshes read into their stores and statistics (or taken from a resume's cache).
  void ingest_both(TempDir& scratch, IngestResult& a, IngestResult& b) {
    IngestOptions io;
    io.memory_bytes = plan_.ingest;
    io.crease_angle = o_.crease_angle;
    io.build_store = true;
    io.store_memory_max = plan_.store_in_memory;
    // Between phases, what the allocator kept of the last one goes back to the system:
    // the budget is the process's, not malloc's.
    a = ingest_cached(o_.mesh_a, io, rank_dir_, "a", scratch, ctl_);
    malloc_trim(0);
    b = ingest_cached(o_.mesh_b, io, rank_dir_, "b", scratch, ctl_);
    malloc_trim(0);
    r_.a = a.stats;
    r_.b = b.stats;
    if (o_.transform_a) r_.a.transform.assign(o_.transform_a->m.begin(), o_.transform_a->m.end());
    if (o_.transform_b) r_.b.transform.assign(o_.transform_b->m.begin(), o_.transform_b->m.end());
    r_.ingest_a = a.timing;
    r_.ingest_b = b.timing;
    r_.read_seconds = t0_.seconds();
    if (r_.b.faces == 0)
      throw InputError(o_.mesh_b + ": no faces (a point cloud?): there is no surface to measure distances to");
    if (o_.symmetric && r_.a.faces == 0) throw InputError(o_.mesh_a + ": no faces: there is no surface to measure distances to");
    check_valence(r_.b, o_.mesh_b);
    if (o_.symmetric) check_valence(r_.a, o_.mesh_a);
  }

  // A mesh measured against whose vertex has more than --max-valence faces: those faces
  // pass through every cell around the vertex, and all are tested by the queries there (a
  // polygon of 200,000 corners, a fan of slivers at its first corner, took hours: every
  // query tested 35,000 of them). Refused before any index is built.
  void check_valence(const MeshStats& m, const std::string& name) const {
    if (o_.max_valence == 0 || m.max_vertex_faces <= o_.max_valence) return;
    throw InputError(name + ": vertex " + std::to_string(m.busiest_vertex) + " is a corner of " +
                     std::to_string(m.max_vertex_faces) +
                     " faces (a polygon of many corners, triangulated as a fan?): " +
                     "in the mesh measured against, every query near them would test them all; split it into smaller " +
                     "polygons, or raise --max-valence (now " + std::to_string(o_.max_valence) + "; 0: no limit)");
  }

  void side_specs(SideSpec spec[2]) const {
    spec[0].side = Side::forward;
    spec[0].h = lattice_spacing(r_.a, o_, o_.mesh_a);
    spec[0].diagonal = r_.a.bbox_diagonal;
    if (o_.symmetric) {
      spec[1].side = Side::backward;
      spec[1].h = lattice_spacing(r_.b, o_, o_.mesh_b);
      spec[1].diagonal = r_.b.bbox_diagonal;
    }
    // The step as the user gave it (-l), not 100 h / diagonal again (0.09999999999999999
    // for 0.1); with -n it is derived from h (SideSpec::step_percent).
    for (int s = 0; s < (o_.symmetric ? 2 : 1); ++s) spec[s].step = o_.samples ? 0.0 : o_.step;
  }

  // The run file of a new run: -o's, or a temporary one for the visual outputs (which come
  // from a run file); none for a text report alone.
  std::unique_ptr<RunFile> new_run_file(const TempDir& scratch, const SideSpec spec[2]) const {
    const bool visual = !o_.text_only && (!o_.color.empty() || o_.color_mode != ColorMode::vertex || !o_.html.empty());
    std::string run_path = o_.output;
    if (run_path.empty() && visual) run_path = scratch.file("colors.h5");
    if (run_path.empty()) return nullptr;
    return create_run_file(run_path, spec, true);
  }

  // A run file of this run's identity, meshes and sides at `path` (a rank's part: not
  // compressed).
  std::unique_ptr<RunFile> create_run_file(const std::string& path, const SideSpec spec[2], bool compress) const {
    const double h[2] = {spec[0].h, spec[1].h};
    const double step[2] = {spec[0].step_percent(), spec[1].step_percent()};
    return RunFile::create(path, id_, command_line(o_), r_.a, r_.b, h, step, compress);
  }

  // Side s: from the run file if it is done there, else computed (into the run file, if
  // any, and finished there).
  SideResult compare_side(int s, const TriangleStore& pivot, const TriangleStore& other, const SideSpec& spec,
                          RunFile* run, RankParts* parts, TempDir& scratch) {
    SideResult res;
    if (parts && parts->side_done(side_of(s))) {
      res = side_result_of(run ? run->summary() : RunFile::open_read(o_.output)->summary(), static_cast<std::size_t>(s));
    } else if (parts) {
      ranked_side(s, pivot, other, spec, run, *parts, scratch, res);
    } else if (run && run->side_done(side_of(s))) {
      res = side_result_of(run->summary(), static_cast<std::size_t>(s));
    } else if (run) {
      RunSink sink(*run);
      res = run_side(pivot, other, spec, o_, plan_, scratch, ctl_, &sink);
      feature_edges(s, pivot, other, spec, res, scratch, run);
      res.stats.percentiles = run->finish_side(side_of(s), res.verify, res.small_faces, plan_.chunk, scratch.path(), ctl_);
    } else {
      res = run_side(pivot, other, spec, o_, plan_, scratch, ctl_, nullptr);
      feature_edges(s, pivot, other, spec, res, scratch, nullptr);
    }
    // (Fewer than 10 expected were refused above; none at all is then a draw of odds
    // below e^-10, but still never a result.)
    const SideStats& st = res.stats;
    if (st.samples == 0 && st.samples_beyond + st.samples_on_boundary > 0)
      throw InputError((s == 0 ? o_.mesh_a : o_.mesh_b) + ": every sample was counted apart (" +
                       std::to_string(st.samples_beyond) + " beyond --max-distance, " +
                       std::to_string(st.samples_on_boundary) +
                       " nearest to the other's border): the meshes do not overlap there; check their placement");
    if (res.stats.samples == 0)
      throw InputError((s == 0 ? o_.mesh_a : o_.mesh_b) + ": no sample fell on it at the step h = " +
                       std::to_string(spec.h) + " (its faces are smaller): give -n SAMPLES");
    return res;
  }

  // Side s under mpirun with a run file: every rank its share into its part; rank 0 joins
  // them into the run file and finishes the side there (its percentiles from the run
  // file's samples). The forward side of -s is joined in the background while the
  // backward side runs, and finished once the backward side's pieces are all committed.
  void ranked_side(int s, const TriangleStore& pivot, const TriangleStore& other, const SideSpec& spec, RunFile* run,
                   RankParts& parts, TempDir& scratch, SideResult& res) {
    res = run_side(pivot, other, spec, o_, plan_, scratch, ctl_, &parts);
    if (parts.joining()) {
      // (Before anything else here uses the run file: the join's thread has it alone.)
      parts.joined();
      r_.forward.join_seconds = parts.join_seconds();
      if (run)
        r_.forward.stats.percentiles =
            run->finish_side(Side::forward, r_.forward.verify, r_.forward.small_faces, plan_.chunk, scratch.path(), ctl_);
    }
    feature_edges(s, pivot, other, spec, res, scratch, run);
    if (s == 0 && o_.symmetric) {
      parts.join_in_background(side_of(s), *res.vertices, ctl_);
      return;
    }
    parts.join(side_of(s), *res.vertices, ctl_, side_name(side_of(s)));
    res.join_seconds = parts.join_seconds();
    if (run) res.stats.percentiles = run->finish_side(side_of(s), res.verify, res.small_faces, plan_.chunk, scratch.path(), ctl_);
  }

  // --feature-edges: side s's feature-edge distance (feature_side.h), its samples into the
  // run file, if any, before the side is marked done. (Under mpirun every rank computes it
  // whole: the edges are few against the faces.)
  void feature_edges(int s, const TriangleStore& pivot, const TriangleStore& other, const SideSpec& spec,
                     SideResult& res, TempDir& scratch, RunFile* run) const {
    if (!o_.feature_edges) return;
    const Stopwatch clock;
    FeatureParams p;
    p.h = spec.h;
    p.crease_angle = o_.crease_angle;
    if (res.stats.beyond_counted) p.max_distance = res.max_distance;
    // (After the side: its index and chunks are gone, the stores stay.)
    p.sort_memory = 4 * plan_.chunk;
    p.index_memory = plan_.index;
    // Each mesh's edges found once: with -s the backward side takes both from the forward's
    // files, and removes them.
    if (o_.symmetric) {
      p.pivot_cache = scratch.file(s == 0 ? "feature-edges-a" : "feature-edges-b");
      p.other_cache = scratch.file(s == 0 ? "feature-edges-b" : "feature-edges-a");
    }
    std::uint64_t row = 0;
    std::function<void(const FeatureRows&)> rows;
    if (run)
      rows = [&](const FeatureRows& b) {
        run->write_feature_rows(side_of(s), row, b);
        row += b.size();
      };
    res.features = feature_side(pivot, other, p, scratch, ctl_, side_name(side_of(s)), rows);
    if (s == 1)
      for (const std::string* f : {&p.pivot_cache, &p.other_cache}) remove_tree(*f);
    if (run) run->store_features(side_of(s), *res.features);
    res.feature_seconds = clock.seconds();
  }

  const CompareOptions& o_;
  const Control& ctl_;
  const Stopwatch t0_;
  const std::uint64_t memory_limit_;
  const unsigned threads_;
  tbb::global_control parallelism_;
  const MemoryPlan plan_;
  const RunIdentity id_;
  // Under mpirun with a run file (rank_parts.h); rank 0, the one that writes it and reports.
  const bool ranked_, lead_;
  std::string keep_dir_, rank_dir_;
  std::unique_ptr<TempDir> persistent_, rank_keep_;
  std::unique_ptr<RunLock> lock_;
  CompareResult r_;
};

}  // namespace

CompareResult run_compare(const CompareOptions& o, const Control& ctl) {
  check_outputs(o);  // before any work
  ReadOptions ro;
  ro.grid_max_edge = o.grid_max_edge;
  // (The same file as both meshes, placed twice, would need two readers of one path.)
  if (absolute_path(o.mesh_a) == absolute_path(o.mesh_b) && o.transform_a.has_value() != o.transform_b.has_value())
    throw UsageError(o.mesh_a + " is both meshes, but only one of them is transformed: copy the file for the other");
  if (absolute_path(o.mesh_a) == absolute_path(o.mesh_b) && o.transform_a && o.transform_a->m != o.transform_b->m)
    throw UsageError(o.mesh_a + " is both meshes, with two transforms: copy the file for one of them");
  if (o.transform_a) ro.transforms.push_back({absolute_path(o.mesh_a), *o.transform_a});
  if (o.transform_b) ro.transforms.push_back({absolute_path(o.mesh_b), *o.transform_b});
  set_read_options(ro);  // every reader of the run, the disk plan's and the outputs' too
  return CompareJob(o, ctl).run();
}

}  // namespace metro
