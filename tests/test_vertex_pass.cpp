// compare/vertex_pass.cpp and vertex_stream.cpp: the pivot's vertices welded in a hash
// table, in a window over the store or by an external sort, and located: the same maxima
// and count, bit for bit, whichever way, with one grid or with bricks.

#include <gtest/gtest.h>
#include <oneapi/tbb/global_control.h>

#include <cstring>
#include <filesystem>
#include <limits>
#include <random>

#include "compare/vertex_pass.h"
#include "compare/vertex_stream.h"
#include "helpers.h"
#include "metro/ingest/ingest.h"

using namespace metro;
using namespace metro::test;

namespace {

// `pivot` against `index` the three ways; the stream under `stream_memory`. Returns the
// stream's result.
VertexPassResult expect_three_ways_alike(const IngestResult& pivot, const NearestIndex& index, TempDir& tmp,
                                         std::size_t stream_memory = std::size_t(2) << 20) {
  const Box3 box = pivot.stats.bbox;
  const auto by = [&](VertexPath p, std::size_t memory) {
    return evaluate_vertices_by(p, *pivot.store, box, index, SignFrom::pivot, 0.01, memory, tmp, Control(), "t");
  };
  const VertexPassResult table = by(VertexPath::table, std::size_t(1) << 30);
  const VertexPassResult stream = by(VertexPath::stream, stream_memory);
  const VertexPassResult sort = by(VertexPath::sort, 0);
  // The stream in one part and in three (its parts follow the threads metro may use).
  const auto in_parts = [&](std::size_t threads) {
    tbb::global_control g(tbb::global_control::max_allowed_parallelism, threads);
    return by(VertexPath::stream, stream_memory);
  };
  const VertexPassResult one = in_parts(1), three = in_parts(3);
  EXPECT_EQ(table.path, VertexPath::table);
  EXPECT_EQ(sort.path, VertexPath::sort);
  for (const VertexPassResult* r : {&stream, &sort, &one, &three}) {
    EXPECT_EQ(r->maxima.evaluated, table.maxima.evaluated);
    for (int k = 0; k < 3; ++k) EXPECT_EQ(r->maxima.max[k], table.maxima.max[k]) << k;
  }
  return stream;
}

IngestResult ingest(Scratch& s, const std::string& name, const PolyMesh& m) {
  IngestOptions io;
  io.build_store = true;
  return ingest_mesh(s.write(name, ply_float(m)), io, s.dir());
}

// Every corner its own vertex; the copies of a vertex at z = 0 alternate 0.0 and -0.0,
// which weld.
PolyMesh soup_of(const PolyMesh& m) {
  PolyMesh soup;
  for (const auto& f : m.faces) {
    std::vector<std::uint32_t> g;
    for (auto k : f) {
      g.push_back(static_cast<std::uint32_t>(soup.vertices.size()));
      Vec3 v = m.vertices[static_cast<std::size_t>(k)];
      if (v.z == 0 && soup.vertices.size() % 2) v.z = -0.0;
      soup.vertices.push_back(v);
    }
    soup.faces.push_back(g);
  }
  return soup;
}

// The bumpy grid with noise on two heights in three (float-exact); the column x = 0 at 0.
PolyMesh noisy_grid(int nx, int ny, unsigned seed) {
  PolyMesh g = triangulated(grid(nx, ny, 0, true));
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1e-3, 1e-3);
  for (auto& v : g.vertices)
    if (v.x != 0 && rng() % 3) v.z = double(float(v.z + u(rng)));
  return g;
}

// On generated sheets against a plane (one grid and bricks): a noisy grid; its soup, with
// signed zeros; the grid with long slivers across it that share its vertices (their
// corners take the longest reach, the others the grid's); a fan whose faces are all long
// (every vertex open to the end); each in a window that holds its vertices, and in one of
// 256 vertices, which spills.
TEST(VertexPass, TheTableTheStreamAndTheSortAlike) {
  Scratch s;
  const PolyMesh g = noisy_grid(100, 80, 11);
  PolyMesh slivers = g;
  for (std::uint32_t i = 0; i < 40; ++i)
    slivers.faces.push_back({i * 7, static_cast<std::uint32_t>(g.vertices.size() - 1 - i * 13), i * 7 + 101});
  PolyMesh fan;
  fan.vertices.push_back({0.5, 0.5, 0.0});
  for (int k = 0; k <= 3000; ++k) {
    const double a = 2 * M_PI * k / 3000;
    fan.vertices.push_back({0.5 + 0.5 * std::cos(a), 0.5 + 0.5 * std::sin(a), double(float(0.001 * (k % 7)))});
    if (k) fan.faces.push_back({0, static_cast<std::uint32_t>(k), static_cast<std::uint32_t>(k + 1)});
  }
  const IngestResult plane = ingest(s, "plane.ply", triangulated(grid(70, 70)));
  const auto one = make_memory_index(*plane.store);
  const auto bricks = make_brick_index(*plane.store, 2.0, 48 << 10, s.dir(), Control());
  ASSERT_GT(bricks->parts(), 1u);
  struct Case {
    const char* name;
    PolyMesh mesh;
  } cases[] = {{"grid.ply", g}, {"soup.ply", soup_of(g)}, {"slivers.ply", slivers}, {"fan.ply", fan}};
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    const IngestResult p = ingest(s, c.name, c.mesh);
    ASSERT_TRUE(p.store->order_frame());
    for (const NearestIndex* index : {one.get(), bricks.get()}) {
      const VertexPassResult r = expect_three_ways_alike(p, *index, s.dir());
      EXPECT_EQ(r.path, VertexPath::stream);
      if (std::string(c.name) != "fan.ply") {
        // The window holds a small part of the vertices at a time (the sheet's seams).
        EXPECT_LT(r.window_peak, r.maxima.evaluated / 8) << r.window_peak;
        EXPECT_GT(r.window_peak, 0u);
        EXPECT_EQ(r.spilled, 0u);
      } else {
        EXPECT_EQ(r.maxima.evaluated, 3002u);
      }
      // In a window of 256 vertices the ones open longest spill, with the same bits.
      const VertexPassResult small = expect_three_ways_alike(p, *index, s.dir(), 0);
      EXPECT_EQ(small.path, VertexPath::stream);
      EXPECT_LE(small.window_peak, 256u);
      EXPECT_GT(small.spilled, 0u);
    }
  }
  // A store reopened without its order frame is sorted.
  IngestOptions io;
  io.build_store = true;
  io.force_store_file = true;
  const IngestResult q = ingest_mesh(s.write("grid2.ply", ply_float(g)), io, s.dir());
  ASSERT_FALSE(q.store->in_memory());
  const std::unique_ptr<TriangleStore> bare = open_store(q.store->path(), q.store->float_coords());
  ASSERT_FALSE(bare->order_frame());
  const VertexPassResult b = evaluate_vertices_by(VertexPath::stream, *bare, q.stats.bbox, *one, SignFrom::pivot, 0.01,
                                                  std::size_t(2) << 20, s.dir(), Control(), "t");
  EXPECT_EQ(b.path, VertexPath::sort);
  const VertexPassResult t = evaluate_vertices_by(VertexPath::table, *q.store, q.stats.bbox, *one, SignFrom::pivot,
                                                  0.01, std::size_t(1) << 30, s.dir(), Control(), "t");
  EXPECT_EQ(b.maxima.evaluated, t.maxima.evaluated);
  for (int k = 0; k < 3; ++k) EXPECT_EQ(b.maxima.max[k], t.maxima.max[k]);
}

// Every real scan of ../shared/datasets against a coarse sphere in its box: the stream
// (in an 8 MiB window, and spilling in one of 256 vertices) and the sort give the
// table's bits.
TEST(VertexPass, TheThreeWaysAlikeOnTheRealScans) {
  if (!have_datasets()) GTEST_SKIP() << "no ../shared/datasets";
  Scratch s;
  std::size_t scans = 0;
  for (const auto& e : std::filesystem::recursive_directory_iterator(datasets())) {
    const std::string ext = e.path().extension().string();
    if (!e.is_regular_file() || !(ext == ".ply" || ext == ".off" || ext == ".obj" || ext == ".stl")) continue;
    SCOPED_TRACE(e.path().string());
    ++scans;
    TempDir tmp("", "metro-vertices");
    IngestOptions io;
    io.build_store = true;
    const IngestResult p = ingest_mesh(e.path().string(), io, tmp);
    if (p.stats.faces == 0) continue;
    PolyMesh sphere = icosphere(2, 0.3 * p.stats.bbox_diagonal);
    for (auto& v : sphere.vertices) v = v + p.stats.bbox.center();
    const IngestResult other = ingest(s, "sphere.ply", sphere);
    const auto index = make_memory_index(*other.store);
    const VertexPassResult r = expect_three_ways_alike(p, *index, tmp, std::size_t(8) << 20);
    EXPECT_EQ(r.path, VertexPath::stream);
    // And in a window of 256 vertices, spilling.
    const VertexPassResult small = evaluate_vertices_by(VertexPath::stream, *p.store, p.stats.bbox, *index,
                                                        SignFrom::pivot, 0.01, 0, tmp, Control(), "t");
    EXPECT_EQ(small.path, VertexPath::stream);
    if (r.window_peak > 256) {
      EXPECT_GT(small.spilled, 0u);
    }
    EXPECT_EQ(small.maxima.evaluated, r.maxima.evaluated);
    for (int k = 0; k < 3; ++k) EXPECT_EQ(small.maxima.max[k], r.maxima.max[k]) << k;
  }
  EXPECT_EQ(scans, 40u);
}

// next_up, which the window's closing keys use, is std::nextafter(x, +infinity): at the
// zeros, the denormals, the largest finite values, the infinities, a NaN and random bits.
TEST(VertexPass, NextUpIsNextAfterTowardsInfinity) {
  std::vector<double> xs = {0.0, -0.0, std::numeric_limits<double>::denorm_min(),
                            -std::numeric_limits<double>::denorm_min(), std::numeric_limits<double>::min(),
                            -std::numeric_limits<double>::min(), std::numeric_limits<double>::max(),
                            -std::numeric_limits<double>::max(), INFINITY, -INFINITY, 1.0, -1.0};
  std::mt19937_64 rng(5);
  for (int k = 0; k < 100000; ++k) {
    const std::uint64_t b = rng();
    double x;
    std::memcpy(&x, &b, sizeof x);
    xs.push_back(x);
  }
  for (double x : xs) {
    const double want = std::nextafter(x, INFINITY), got = next_up(x);
    if (std::isnan(x)) {
      EXPECT_TRUE(std::isnan(got));
      continue;
    }
    std::uint64_t bw, bg;
    std::memcpy(&bw, &want, sizeof bw);
    std::memcpy(&bg, &got, sizeof bg);
    EXPECT_EQ(bg, bw) << x;
  }
}

}  // namespace
