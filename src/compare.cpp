#include "metro/compare.h"

#include <oneapi/tbb/blocked_range.h>
#include <oneapi/tbb/enumerable_thread_specific.h>
#include <oneapi/tbb/global_control.h>
#include <oneapi/tbb/info.h>
#include <oneapi/tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <future>
#include <queue>
#include <thread>

#include "metro/embree_index.h"
#include "metro/error.h"
#include "metro/ingest.h"
#include "metro/json.h"
#include "metro/memory_budget.h"
#include "metro/rng.h"
#include "metro/sample_faces.h"
#include "metro/temp_dir.h"
#include "nearest_index.h"
#include "side_runner.h"

namespace metro {

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

}  // namespace

std::optional<VerifyResult> CompareResult::verify() const {
  if (!forward.verify) return std::nullopt;
  VerifyResult v = *forward.verify;
  if (backward && backward->verify) {
    v.samples += backward->verify->samples;
    v.max_abs_diff = std::max(v.max_abs_diff, backward->verify->max_abs_diff);
  }
  return v;
}

double lattice_spacing(const MeshStats& pivot, const CompareOptions& o, const std::string& name) {
  if (pivot.faces == 0) throw InputError(name + ": no faces (a point cloud?): there is no surface to sample");
  if (!(pivot.area > 0)) throw InputError(name + ": every face has zero area: there is no surface to sample");
  if (o.samples) return std::sqrt(pivot.area / static_cast<double>(*o.samples));
  if (!(pivot.bbox_diagonal > 0)) throw InputError(name + ": the bounding box has zero diagonal");
  return o.step / 100.0 * pivot.bbox_diagonal;
}

CompareResult run_compare(const CompareOptions& o, const Control& ctl) {
  const auto t0 = Clock::now();
  CompareResult r;
  r.memory_limit = o.memory_limit ? o.memory_limit : default_memory_limit();
  r.threads = o.threads ? o.threads : std::max(1u, static_cast<unsigned>(tbb::info::default_concurrency()));
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism, r.threads);
  const MemoryPlan plan = plan_memory(r.memory_limit);

  TempDir scratch(o.tmp_dir, "metro");
  IngestOptions io;
  io.memory_bytes = plan.ingest;
  io.crease_angle = o.crease_angle;
  io.build_store = true;
  io.store_memory_max = plan.store_in_memory;
  IngestResult a = ingest_mesh(o.mesh_a, io, scratch, ctl);
  IngestResult b = ingest_mesh(o.mesh_b, io, scratch, ctl);
  r.a = a.stats;
  r.b = b.stats;
  r.read_seconds = since(t0);

  if (r.b.faces == 0) throw InputError(o.mesh_b + ": no faces (a point cloud?): there is no surface to measure distances to");
  const double da = r.a.bbox_diagonal, db = r.b.bbox_diagonal;
  if (std::max(da, db) > 1.1 * std::min(da, db))
    r.warnings.push_back("the bounding-box diagonals differ by more than 10% (" + format_double(da) + " and " +
                         format_double(db) + "): the meshes may not describe the same surface");

  SideSpec fwd;
  fwd.side = 0;
  fwd.h = lattice_spacing(r.a, o, o.mesh_a);
  fwd.diagonal = r.a.bbox_diagonal;
  r.forward = run_side(*a.store, *b.store, fwd, o, plan, scratch, ctl);
  if (o.symmetric) {
    SideSpec bwd;
    bwd.side = 1;
    bwd.h = lattice_spacing(r.b, o, o.mesh_b);
    bwd.diagonal = r.b.bbox_diagonal;
    r.backward = run_side(*b.store, *a.store, bwd, o, plan, scratch, ctl);
    r.hausdorff = std::max(r.forward.stats.max, r.backward->stats.max);
  }
  r.seconds = since(t0);
  return r;
}

}  // namespace metro
