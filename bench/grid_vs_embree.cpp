// grid_vs_embree: the face grid against Embree's rtcPointQuery (the same exact distance
// in its callback) on random points around every real scan: a million points a mesh
// (half in the bounding box grown by 10%, half within 1% of the diagonal of a random
// vertex), the largest relative difference of distances, and each index's time.
//
//   grid_vs_embree [--points N] [--threads T] MESH...

#include <oneapi/tbb/enumerable_thread_specific.h>
#include <oneapi/tbb/global_control.h>
#include <oneapi/tbb/parallel_for.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>

#include "metro/index/embree_index.h"
#include "metro/index/face_grid.h"
#include "metro/ingest/ingest.h"

using namespace metro;
using Clock = std::chrono::steady_clock;

int main(int argc, char** argv) {
  int n = 1000000;
  unsigned threads = 2;
  std::vector<std::string> meshes;
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "--points" && i + 1 < argc) n = std::atoi(argv[++i]);
    else if (a == "--threads" && i + 1 < argc) threads = static_cast<unsigned>(std::atoi(argv[++i]));
    else meshes.push_back(a);
  }
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
  std::printf("| mesh | faces | points | grid s | Embree s | max relative difference | differing faces (ties) |\n|---|---:|---:|---:|---:|---:|---:|\n");
  double worst_all = 0;
  for (const auto& path : meshes) {
    TempDir tmp("", "grid-vs-embree");
    IngestOptions io;
    io.build_store = true;
    IngestResult r = ingest_mesh(path, io, tmp);
    if (r.stats.faces == 0) continue;
    std::vector<StoredTriangle> t;
    r.store->read(0, r.store->size(), t);
    const Box3 b = r.stats.bbox;
    const double diag = b.diagonal();
    std::vector<Vec3> pts(static_cast<std::size_t>(n));
    std::mt19937_64 rng(12345);
    std::uniform_real_distribution<double> u(0, 1);
    for (int q = 0; q < n; ++q) {
      if (q % 2) {
        pts[q] = b.lo + Vec3{u(rng) * b.size().x, u(rng) * b.size().y, u(rng) * b.size().z} * 1.2 - b.size() * 0.1;
      } else {
        const auto& tri = t[rng() % t.size()];
        pts[q] = tri.v[rng() % 3] + Vec3{u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5} * (0.02 * diag);
      }
    }
    FaceGrid grid(t, b.lo, choose_cell_size(t, 2.0));
    EmbreeIndex embree(t);
    std::vector<NearestHit> gh(static_cast<std::size_t>(n)), eh(static_cast<std::size_t>(n));
    tbb::enumerable_thread_specific<FaceGrid::ScratchPtr> scratch([&] { return grid.make_scratch(); });
    auto t0 = Clock::now();
    tbb::parallel_for(tbb::blocked_range<int>(0, n, 1024), [&](const tbb::blocked_range<int>& range) {
      auto& s = scratch.local();
      std::uint64_t tested = 0;
      std::uint32_t hint = std::numeric_limits<std::uint32_t>::max();
      for (int q = range.begin(); q != range.end(); ++q) {
        grid.nearest(pts[q], hint, gh[q], *s, tested);
        hint = gh[q].local;
      }
    });
    auto t1 = Clock::now();
    tbb::parallel_for(tbb::blocked_range<int>(0, n, 1024), [&](const tbb::blocked_range<int>& range) {
      for (int q = range.begin(); q != range.end(); ++q) eh[q] = embree.nearest(pts[q]);
    });
    auto t2 = Clock::now();
    double worst = 0;
    int other_face = 0;
    for (int q = 0; q < n; ++q) {
      const double a = std::sqrt(gh[q].d2), e = std::sqrt(eh[q].d2);
      worst = std::max(worst, std::fabs(a - e) / std::max(e, 1e-300));
      other_face += gh[q].face != eh[q].face;
    }
    worst_all = std::max(worst_all, worst);
    std::printf("| %s | %llu | %d | %.3f | %.3f | %.3g | %d |\n", path.substr(path.find_last_of('/') + 1).c_str(),
                static_cast<unsigned long long>(r.stats.faces), n, std::chrono::duration<double>(t1 - t0).count(),
                std::chrono::duration<double>(t2 - t1).count(), worst, other_face);
    std::fflush(stdout);
  }
  std::printf("\nlargest relative difference over all meshes: %.3g\n", worst_all);
  return worst_all <= 1e-12 ? 0 : 1;
}
