// grid_build: how fast a FaceGrid is built, as a brick index builds one at each brick
// load: the mesh's triangles cut into cubes of about `--faces` faces each (cube and
// halo, as the bricks are), each cube's grid built `--reps` times, first into fresh
// arrays and then into the arrays of the grid before it (what the brick cache does).
// Faces per second of the builds, and the cell references a face.
//
//   grid_build [--faces 150000] [--reps 3] [--threads T] [--cell-factor 1] MESH

#include <oneapi/tbb/global_control.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <string>

#include "metro/index/face_grid.h"
#include "metro/ingest/ingest.h"

using namespace metro;
using Clock = std::chrono::steady_clock;

int main(int argc, char** argv) {
  std::size_t per_brick = 150000;
  int reps = 3;
  unsigned threads = 2;
  double cell_factor = 1.0;
  std::string mesh;
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "--faces" && i + 1 < argc) per_brick = static_cast<std::size_t>(std::atof(argv[++i]));
    else if (a == "--reps" && i + 1 < argc) reps = std::atoi(argv[++i]);
    else if (a == "--threads" && i + 1 < argc) threads = static_cast<unsigned>(std::atoi(argv[++i]));
    else if (a == "--cell-factor" && i + 1 < argc) cell_factor = std::atof(argv[++i]);
    else mesh = a;
  }
  if (mesh.empty()) {
    std::fprintf(stderr, "usage: grid_build [--faces N] [--reps R] [--threads T] [--cell-factor F] MESH\n");
    return 1;
  }
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
  TempDir tmp("", "grid-build");
  IngestOptions io;
  io.build_store = true;
  IngestResult r = ingest_mesh(mesh, io, tmp);
  std::vector<StoredTriangle> t;
  r.store->read(0, r.store->size(), t);
  if (t.empty()) return 1;
  const Box3 box = r.stats.bbox;
  const double cell = choose_cell_size(t, cell_factor);
  // Cubes on a lattice of side s, with a halo of 3 cells: s from the mean faces per cube.
  const double s = std::cbrt(box.size().x * box.size().y * box.size().z) *
                   std::sqrt(static_cast<double>(per_brick) / static_cast<double>(t.size()));
  const double halo = 3 * cell;
  std::map<std::tuple<int, int, int>, std::vector<StoredTriangle>> cubes;
  for (const auto& tri : t) {
    const Vec3 c = (tri.v[0] + tri.v[1] + tri.v[2]) / 3.0;
    cubes[{static_cast<int>(std::floor((c.x - box.lo.x) / s)), static_cast<int>(std::floor((c.y - box.lo.y) / s)),
           static_cast<int>(std::floor((c.z - box.lo.z) / s))}]
        .push_back(tri);
  }
  double fresh = 0, reused = 0, faces = 0, refs = 0;
  FaceGrid::Storage spare;
  for (const auto& [key, tris] : cubes) {
    Box3 region;
    region.lo = box.lo + Vec3{std::get<0>(key) * s - halo, std::get<1>(key) * s - halo, std::get<2>(key) * s - halo};
    region.hi = region.lo + Vec3{s + 2 * halo, s + 2 * halo, s + 2 * halo};
    for (int k = 0; k < reps; ++k) {
      const bool reuse = k > 0;
      const auto t0 = Clock::now();
      FaceGrid g(
          tris.size(), [&](std::size_t first, std::size_t count, std::vector<StoredTriangle>& out) {
            out.assign(tris.begin() + static_cast<std::ptrdiff_t>(first), tris.begin() + static_cast<std::ptrdiff_t>(first + count));
          },
          box.lo, cell, region, reuse ? std::move(spare) : FaceGrid::Storage());
      const double sec = std::chrono::duration<double>(Clock::now() - t0).count();
      (reuse ? reused : fresh) += sec;
      if (k == 0) {
        faces += static_cast<double>(tris.size());
        refs += static_cast<double>(g.references());
      }
      spare = g.take_storage();
    }
  }
  std::printf("| mesh | faces | cubes | threads | refs a face | fresh arrays, faces/s | reused arrays, faces/s |\n");
  std::printf("|---|---:|---:|---:|---:|---:|---:|\n");
  std::printf("| %s | %zu | %zu | %u | %.2f | %.3g | %.3g |\n", mesh.c_str(), t.size(), cubes.size(), threads, refs / faces,
              faces / fresh, reps > 1 ? faces * (reps - 1) / reused : 0.0);
  return 0;
}
