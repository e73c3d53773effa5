// ingest_stages: seconds of each stage of metro's ingest of one file (decode, dereference,
// faces, edges, components, store: IngestTiming), the least of several runs in one process,
// for the profile of `metro stats` and of a comparison's reading (docs/performance.md).
//
//   ingest_stages FILE [--reps R] [--threads T] [--store] [--memory-limit MiB]

#include <oneapi/tbb/global_control.h>
#include <oneapi/tbb/info.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "metro/core/error.h"
#include "metro/ingest/ingest.h"

using namespace metro;

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: ingest_stages FILE [--reps R] [--threads T] [--store] [--memory-limit MiB]\n");
    return 1;
  }
  int reps = 5;
  unsigned threads = 0;
  IngestOptions io;
  io.memory_bytes = std::size_t(4) << 30;
  for (int i = 2; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--reps" && i + 1 < argc) reps = std::atoi(argv[++i]);
    else if (a == "--threads" && i + 1 < argc) threads = static_cast<unsigned>(std::atoi(argv[++i]));
    else if (a == "--store") io.build_store = true;
    else if (a == "--memory-limit" && i + 1 < argc) io.memory_bytes = std::strtoull(argv[++i], nullptr, 10) << 20;
  }
  if (threads == 0) threads = static_cast<unsigned>(tbb::info::default_concurrency());
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
  try {
    IngestTiming best;
    double best_total = 1e300, best_wall = 1e300;
    for (int r = 0; r < reps; ++r) {
      TempDir scratch("", "ingest-stages");
      const auto t0 = std::chrono::steady_clock::now();
      IngestResult res = ingest_mesh(argv[1], io, scratch);
      const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      best_wall = std::min(best_wall, wall);
      if (res.timing.total() < best_total) {
        best_total = res.timing.total();
        best = res.timing;
      }
    }
    std::printf("file\t%s\nthreads\t%u\nreps\t%d\n", argv[1], threads, reps);
    std::printf("decode\t%.4f\ndereference\t%.4f\nfaces\t%.4f\nedges\t%.4f\ncomponents\t%.4f\nstore\t%.4f\n",
                best.decode, best.dereference, best.faces, best.edges, best.components, best.store);
    std::printf("total\t%.4f\nwall\t%.4f\n", best_total, best_wall);
  } catch (const Error& e) {
    std::fprintf(stderr, "ingest_stages: %s\n", e.what());
    return 2;
  }
  return 0;
}
