// bench_sides: times each direction of a comparison — index build, sampling and queries,
// the meshes' reading aside — several times over the same ingested meshes, and prints the
// best (least disturbed) of the runs. The machine is shared and noisy; the minimum of a
// few repetitions is the number to compare.
//
//   bench_sides A B [-n SAMPLES] [--threads T] [--reps R] [--side forward|backward]
//               [--cell-factor F] [--tsv] [--check] [--no-bounds]
// --check: every grouped answer rechecked by its own query (slow; an InternalError, exit 5, if one differs)

#include <oneapi/tbb/global_control.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "metro/compare/compare.h"
#include "metro/ingest/ingest.h"
#include "metro/compare/side_runner.h"

using namespace metro;

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: bench_sides A B [-n SAMPLES] [--threads T] [--reps R] [--tsv]\n");
    return 1;
  }
  CompareOptions o;
  o.mesh_a = argv[1];
  o.mesh_b = argv[2];
  int reps = 3;
  unsigned threads = 1;
  bool tsv = false;
  int only = -1;
  for (int i = 3; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "-n" && i + 1 < argc) o.samples = std::strtoull(argv[++i], nullptr, 10);
    else if (a == "--threads" && i + 1 < argc) threads = static_cast<unsigned>(std::atoi(argv[++i]));
    else if (a == "--reps" && i + 1 < argc) reps = std::atoi(argv[++i]);
    else if (a == "--tsv") tsv = true;
    else if (a == "--check") o.check_groups = true;
    else if (a == "--no-bounds") o.bounds = false;
    else if (a == "--cell-factor" && i + 1 < argc) o.cell_factor = std::atof(argv[++i]);
    else if (a == "--side" && i + 1 < argc) only = std::string(argv[++i]) == "backward" ? 1 : 0;
  }
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
  const MemoryPlan plan = plan_memory(std::uint64_t(8) << 30);
  TempDir scratch("", "bench");
  IngestOptions io;
  io.build_store = true;
  io.store_memory_max = plan.store_in_memory;
  IngestResult a = ingest_mesh(o.mesh_a, io, scratch);
  IngestResult b = ingest_mesh(o.mesh_b, io, scratch);
  for (int side = 0; side < 2; ++side) {
    if (only >= 0 && side != only) continue;
    const MeshStats& ps = side == 0 ? a.stats : b.stats;
    SideSpec spec;
    spec.side = side_of(static_cast<std::size_t>(side));
    spec.h = o.samples ? std::sqrt(ps.area / static_cast<double>(*o.samples)) : o.step / 100.0 * ps.bbox_diagonal;
    spec.diagonal = ps.bbox_diagonal;
    double best = 1e300, best_index = 0;
    SideResult r;
    for (int k = 0; k < reps; ++k) {
      r = run_side(side == 0 ? *a.store : *b.store, side == 0 ? *b.store : *a.store, spec, o, plan, scratch, Control());
      if (r.seconds < best) {
        best = r.seconds;
        best_index = r.index_seconds;
      }
    }
    const double sps = static_cast<double>(r.stats.samples) / best;
    const double tested = static_cast<double>(r.faces_tested) / static_cast<double>(r.stats.samples);
    if (tsv)
      std::printf("%s\t%u\t%llu\t%.4f\t%.4f\t%.0f\t%.3f\n", side == 0 ? "forward" : "backward", threads,
                  static_cast<unsigned long long>(r.stats.samples), best, best_index, sps, tested);
    else
      std::printf("%-8s threads %u  samples %llu  best of %d: %.3f s (index %.3f s)  %.3g samples/s  %.2f faces tested/sample\n",
                  side == 0 ? "forward" : "backward", threads, static_cast<unsigned long long>(r.stats.samples), reps,
                  best, best_index, sps, tested);
  }
  return 0;
}
