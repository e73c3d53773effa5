#include <gtest/gtest.h>
#include <oneapi/tbb/global_control.h>

#include <algorithm>
#include <array>
#include <cstring>
#include <filesystem>
#include <numeric>
#include <optional>
#include <fstream>
#include <map>
#include <random>
#include <regex>
#include <sstream>
#include <set>

#include "helpers.h"
#include "metro/ingest/ingest.h"

using namespace metro;
using namespace metro::test;

namespace {

// A mesh's statistics, with its stars in memory and through their sort: the same bits.
MeshStats stats_of(const std::string& path, std::size_t memory = std::size_t(256) << 20, double crease = 30) {
  MeshStats m[2];
  for (bool sorted : {false, true}) {
    TempDir tmp("", "metro-ingest");
    IngestOptions o;
    o.memory_bytes = memory;
    o.crease_angle = crease;
    o.force_sorted_stars = sorted;
    m[sorted] = ingest_mesh(path, o, tmp).stats;
  }
  EXPECT_EQ(m[0].to_json(), m[1].to_json()) << path;
  EXPECT_EQ(m[0].max_vertex_faces, m[1].max_vertex_faces) << path;
  EXPECT_EQ(m[0].busiest_vertex, m[1].busiest_vertex) << path;
  return m[0];
}

TEST(Ingest, UnitCube) {
  Scratch s;
  MeshStats m = stats_of(s.write("cube.ply", ply_ascii(cube())));
  EXPECT_EQ(m.vertices, 8u);
  EXPECT_EQ(m.faces, 12u);
  EXPECT_DOUBLE_EQ(m.area, 6.0);
  ASSERT_TRUE(m.volume.has_value());
  EXPECT_DOUBLE_EQ(*m.volume, 1.0);
  EXPECT_TRUE(m.closed);
  EXPECT_TRUE(m.manifold);
  EXPECT_TRUE(m.orientable);
  EXPECT_EQ(m.components, 1u);
  EXPECT_EQ(m.edges, 18u);
  EXPECT_EQ(m.boundary_edges, 0u);
  EXPECT_DOUBLE_EQ(m.bbox_diagonal, std::sqrt(3.0));
  EXPECT_NEAR(m.diameter, std::sqrt(3.0), 1e-12);      // the minimal sphere is found here
  EXPECT_DOUBLE_EQ(m.feature_edge_length, 12.0);       // the face diagonals are flat
  EXPECT_DOUBLE_EQ(stats_of(s.path("cube.ply"), 1 << 26, 0).feature_edge_length, 12.0 + 6 * std::sqrt(2.0));
  EXPECT_EQ(stats_of(s.path("cube.ply"), 1 << 26, 91).feature_edge_length, 0.0);
  EXPECT_EQ(m.max_vertex_faces, 6u);  // vertices 0 and 7; the first is named
  EXPECT_EQ(m.busiest_vertex, 0u);
}

// A polygon is a fan at its first corner: that vertex has all its triangles (for
// --max-valence), whatever the budget (a star larger than a block of stars).
TEST(Ingest, TheBusiestVertexIsAPolygonsFirstCorner) {
  Scratch s;
  PolyMesh m = disk_polygon(100000);
  std::rotate(m.faces[0].begin(), m.faces[0].begin() + 7, m.faces[0].end());
  for (std::size_t memory : {std::size_t(256) << 20, std::size_t(32) << 20}) {
    MeshStats st = stats_of(s.write("fan.ply", ply_float(m, true)), memory);
    EXPECT_EQ(st.faces, 99998u);
    EXPECT_EQ(st.max_vertex_faces, 99998u);
    EXPECT_EQ(st.busiest_vertex, 7u);
  }
}

TEST(Ingest, ScaledAndInvertedCubes) {
  Scratch s;
  MeshStats big = stats_of(s.write("c2.off", off(cube(2.0))));
  EXPECT_DOUBLE_EQ(big.area, 24.0);
  EXPECT_DOUBLE_EQ(*big.volume, 8.0);
  PolyMesh inv = cube(1.0);
  for (auto& f : inv.faces) std::swap(f[1], f[2]);
  MeshStats in = stats_of(s.write("inv.ply", ply_ascii(inv)));
  ASSERT_TRUE(in.volume.has_value());
  EXPECT_DOUBLE_EQ(*in.volume, -1.0);  // inward-facing: the volume is negative
  // One face flipped: still closed, no longer consistently oriented -> no volume.
  PolyMesh one = cube(1.0);
  std::swap(one.faces[0][1], one.faces[0][2]);
  MeshStats o = stats_of(s.write("one.ply", ply_ascii(one)));
  EXPECT_FALSE(o.volume.has_value());
  EXPECT_TRUE(o.closed);
  EXPECT_TRUE(o.orientable);  // it could be oriented, it just is not
  EXPECT_EQ(o.misoriented_edges, 3u);
}

TEST(Ingest, SphereHasTheAnalyticAreaAndVolume) {
  Scratch s;
  const double r = 2.5;
  MeshStats m = stats_of(s.write("sphere.ply", ply_big_endian_double(icosphere(5, r))));
  EXPECT_EQ(m.faces, 20480u);
  EXPECT_NEAR(m.area, 4 * M_PI * r * r, 2e-3 * 4 * M_PI * r * r);
  ASSERT_TRUE(m.volume.has_value());
  EXPECT_NEAR(*m.volume, 4.0 / 3.0 * M_PI * r * r * r, 3e-3 * 4.0 / 3.0 * M_PI * r * r * r);
  EXPECT_TRUE(m.closed && m.manifold && m.orientable);
  EXPECT_NEAR(m.diameter, 2 * r, 0.02 * r);  // an approximate minimal sphere, never smaller
  EXPECT_GE(m.diameter, 2 * r * (1 - 1e-9));
}

TEST(Ingest, NonOrientableAndNonManifold) {
  Scratch s;
  // A Moebius strip of 12 quads.
  PolyMesh mob;
  const int n = 12;
  for (int i = 0; i < n; ++i) {
    double a = 2 * M_PI * i / n;
    for (int side : {-1, 1}) {
      double w = 0.3 * side;
      mob.vertices.push_back({(1 + w * std::cos(a / 2)) * std::cos(a), (1 + w * std::cos(a / 2)) * std::sin(a), w * std::sin(a / 2)});
    }
  }
  for (std::uint32_t i = 0; i < n; ++i) {
    std::uint32_t a0 = 2 * i, a1 = 2 * i + 1;
    std::uint32_t b0 = i + 1 < n ? 2 * (i + 1) : 1, b1 = i + 1 < n ? 2 * (i + 1) + 1 : 0;  // the twist
    mob.faces.push_back({a0, b0, b1});
    mob.faces.push_back({a0, b1, a1});
  }
  MeshStats m = stats_of(s.write("moebius.obj", obj(mob)));
  EXPECT_FALSE(m.orientable);
  EXPECT_EQ(m.components, 1u);
  EXPECT_FALSE(m.closed);
  // Three triangles on one edge, and a bowtie vertex.
  PolyMesh nm;
  nm.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {2, 1, 0}, {2, -1, 0}};
  nm.faces = {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}, {1, 5, 6}};
  MeshStats k = stats_of(s.write("nm.ply", ply_ascii(nm)));
  EXPECT_EQ(k.non_manifold_edges, 1u);
  EXPECT_FALSE(k.edge_manifold);
  EXPECT_FALSE(k.vertex_manifold);
  EXPECT_EQ(k.components, 2u);  // {0,1,2} joined through the shared edge; {3} only shares a vertex
  EXPECT_FALSE(k.manifold);
}

TEST(Ingest, SoupsAreWelded) {
  Scratch s;
  MeshStats m = stats_of(s.write("cube.stl", stl_binary(cube())));
  EXPECT_EQ(m.vertices, 8u);
  EXPECT_TRUE(m.closed && m.manifold && m.orientable);
  EXPECT_DOUBLE_EQ(*m.volume, 1.0);
  EXPECT_EQ(m.unreferenced_vertices, 0u);
}

TEST(Ingest, DegenerateAndDuplicateFaces) {
  Scratch s;
  PolyMesh m = triangulated(grid(2, 1));
  m.faces.push_back({0, 1, 1});             // repeated index
  m.vertices.push_back({0.5, 0, 0});        // collinear with 0 and 1
  m.faces.push_back({0, 1, static_cast<std::uint32_t>(m.vertices.size() - 1)});
  m.faces.push_back(m.faces[0]);            // a duplicate
  m.vertices.push_back({9, 9, 9});          // unreferenced
  MeshStats r = stats_of(s.write("d.ply", ply_ascii(m)));
  EXPECT_EQ(r.degenerate_faces, 2u);
  EXPECT_EQ(r.duplicate_faces, 1u);
  EXPECT_EQ(r.unreferenced_vertices, 1u);
  EXPECT_EQ(r.bbox.hi.x, 1.0);  // over referenced vertices only
}

// Duplicates counted in the stars (faces of three distinct vertices, at their lowest) and
// in the sort (faces with a repeated vertex) against a count of sorted triples: copies in
// every winding, threefold copies, repeated-index copies, in a mesh whose faces' lowest
// vertices vary, with the stars in memory and sorted, in one sort and spilled.
TEST(Ingest, DuplicatesCountedInTheStarsAsInTheTriples) {
  Scratch s;
  std::mt19937 rng(11);
  PolyMesh m = triangulated(grid(12, 9));
  const std::size_t base = m.faces.size();
  for (int i = 0; i < 400; ++i) {
    std::vector<std::uint32_t> f = m.faces[rng() % base];
    std::shuffle(f.begin(), f.end(), rng);  // any winding, any corner first
    if (rng() % 5 == 0) f[2] = f[rng() % 2];  // a repeated vertex
    m.faces.push_back(f);
  }
  std::shuffle(m.faces.begin(), m.faces.end(), rng);
  std::map<std::array<std::uint32_t, 3>, int> seen;
  std::uint64_t expected = 0;
  for (const auto& f : m.faces) {
    std::array<std::uint32_t, 3> t = {f[0], f[1], f[2]};
    std::sort(t.begin(), t.end());
    expected += seen[t]++ > 0;
  }
  ASSERT_GT(expected, 300u);
  const std::string path = s.write("dups.ply", ply_ascii(m));
  for (std::size_t memory : {std::size_t(256) << 20, std::size_t(1) << 16})
    EXPECT_EQ(stats_of(path, memory).duplicate_faces, expected) << memory;
}

// The statistics do not depend on the memory budget: a budget that makes every sort spill
// and the union-find page to disk gives the same bits as an in-memory run.
TEST(Ingest, SameStatisticsForAnyBudget) {
  if (!have_datasets()) GTEST_SKIP();
  for (const char* f : {"/stanford_bunny/reconstruction/bun_zipper.ply", "/stanford_dragon/dragon_vrip_res2.ply"}) {
    SCOPED_TRACE(f);
    std::string path = datasets() + f;
    MeshStats big = stats_of(path, std::size_t(1) << 30);
    MeshStats tiny = stats_of(path, std::size_t(2) << 20);
    EXPECT_EQ(big.to_json(), tiny.to_json());
  }
}

// What each stage of the ingest gives, compared between two runs with a message naming
// the stage: the reading (counts, box), the dereference (referenced vertices, diameter, the
// window's corners), the faces' pass (area, volume, degenerate faces), the edges' (stars
// and duplicates), the components' and the store's (every stored triangle's bytes). The
// stars settled in the star window too unless `window_apart` (one run renumbered).
void expect_same_stages(const IngestResult& a, const IngestResult& b, bool window_apart = false) {
  const MeshStats &x = a.stats, &y = b.stats;
  auto same = [](double p, double q) { return std::memcmp(&p, &q, sizeof p) == 0; };
  EXPECT_TRUE(x.vertices == y.vertices && x.faces == y.faces && x.float_coordinates == y.float_coordinates &&
              x.bbox.lo == y.bbox.lo && x.bbox.hi == y.bbox.hi && same(x.bbox_diagonal, y.bbox_diagonal))
      << "decode";
  EXPECT_TRUE(x.unreferenced_vertices == y.unreferenced_vertices && same(x.diameter, y.diameter) &&
              a.timing.corners_in_window == b.timing.corners_in_window)
      << "dereference";
  EXPECT_TRUE(same(x.area, y.area) && x.volume.has_value() == y.volume.has_value() &&
              (!x.volume || same(*x.volume, *y.volume)) && x.degenerate_faces == y.degenerate_faces)
      << "faces";
  EXPECT_TRUE(x.edges == y.edges && x.boundary_edges == y.boundary_edges &&
              x.non_manifold_edges == y.non_manifold_edges && x.misoriented_edges == y.misoriented_edges &&
              x.non_manifold_vertices == y.non_manifold_vertices &&
              same(x.feature_edge_length, y.feature_edge_length) && x.duplicate_faces == y.duplicate_faces &&
              x.max_vertex_faces == y.max_vertex_faces && x.busiest_vertex == y.busiest_vertex &&
              (window_apart || a.timing.stars_in_window == b.timing.stars_in_window))
      << "edges";
  EXPECT_TRUE(x.components == y.components && x.orientable == y.orientable && x.manifold == y.manifold &&
              x.edge_manifold == y.edge_manifold && x.vertex_manifold == y.vertex_manifold && x.closed == y.closed)
      << "components";
  ASSERT_TRUE(a.store && b.store);
  std::vector<StoredTriangle> ta, tb;
  a.store->read(0, a.store->size(), ta);
  b.store->read(0, b.store->size(), tb);
  // (a range image has no faces: no bytes to compare, and memcmp must not see null)
  EXPECT_TRUE(ta.size() == tb.size() &&
              (ta.empty() || std::memcmp(ta.data(), tb.data(), ta.size() * sizeof(StoredTriangle)) == 0))
      << "store";
  EXPECT_EQ(x.to_json(), y.to_json());
}

// A grid whose vertices are stored in a pseudo-random order (faces renumbered): every
// face refers to vertices all over the file, as metro_gen --shuffle writes them.
PolyMesh with_vertices_shuffled(PolyMesh m, unsigned seed) {
  std::vector<std::uint32_t> to(m.vertices.size());
  std::iota(to.begin(), to.end(), 0u);
  std::mt19937 rng(seed);
  std::shuffle(to.begin(), to.end(), rng);
  std::vector<Vec3> v(m.vertices.size());
  for (std::size_t i = 0; i < to.size(); ++i) v[to[i]] = m.vertices[i];
  m.vertices = v;
  for (auto& f : m.faces)
    for (auto& i : f) i = to[i];
  return m;
}

// Every stage of the ingest runs on all threads (reading ahead, the sorts, the faces'
// pipeline, the stars, the star window, the store): one thread and two give the same bits, stage by stage,
// whether the sorts stay in memory or spill runs to disk under 2 MiB, on generated scans
// in vertex order, with their vertices shuffled and with their faces shuffled, on the
// dragon's res2 as VRIP wrote it, and (in memory) on every real scan of ../shared/datasets.
TEST(Ingest, EveryStageTheSameOnOneThreadAsOnTwo) {
  Scratch s;
  const PolyMesh g = triangulated(grid(150, 110, 0, true));
  const PolyMesh in_no_order = faces_shuffled(triangulated(grid(100, 80, 0, true)), 3);
  const std::string generated[] = {s.write("ordered.ply", ply_float(g)),
                                   s.write("shuffled.ply", ply_float(with_vertices_shuffled(g, 7))),
                                   s.write("g.ply", ply_little_endian_camera_zyx(grid(120, 90, 0, true))),
                                   s.write("faces_shuffled.ply", ply_float(in_no_order))};
  std::vector<std::pair<std::string, std::size_t>> inputs;
  for (std::size_t memory : {std::size_t(1) << 30, std::size_t(2) << 20})
    for (const std::string& path : generated) inputs.push_back({path, memory});
  if (have_datasets()) inputs.push_back({datasets() + "/stanford_dragon/dragon_vrip_res2.ply", std::size_t(2) << 20});
  std::size_t real = 0;
  if (have_datasets()) {
    for (const auto& e : std::filesystem::recursive_directory_iterator(datasets())) {
      const std::string ext = e.path().extension().string();
      if (e.is_regular_file() && (ext == ".ply" || ext == ".off" || ext == ".obj" || ext == ".stl")) {
        inputs.push_back({e.path().string(), std::size_t(1) << 30});
        ++real;
      }
    }
    EXPECT_EQ(real, 40u);
  }
  for (const auto& [path, memory] : inputs) {
    SCOPED_TRACE(path + " " + std::to_string(memory));
    IngestResult r[2];
    for (int t = 0; t < 2; ++t) {
      tbb::global_control gc(tbb::global_control::max_allowed_parallelism, t + 1);
      TempDir tmp("", "metro-stages");
      IngestOptions o;
      o.memory_bytes = memory;
      o.build_store = true;
      r[t] = ingest_mesh(path, o, tmp);
    }
    expect_same_stages(r[0], r[1]);
    // (in vertex order under 2 MiB: the stars not in memory, in the star window)
    if (path == generated[0] && memory < (std::size_t(1) << 30)) {
      EXPECT_GT(r[0].timing.stars_in_window, 0u);
    }
  }
}

// A file whose corners outside the vertex window outgrow their sort's memory is
// dereferenced by ranges of vertices instead (vertex_ranges.h): in one range and in
// several, the same bits, stage by stage, as the two sorts, and the same triangles
// streamed (stream_faces), on one thread as on all; on a grid with its vertices shuffled,
// with its faces shuffled too, and with coordinates that are not floats. Ranges too small
// for 64 of them to hold the vertices: the sorts.
TEST(Ingest, TheVertexRangesGiveTheSortsBits) {
  Scratch s;
  PolyMesh g = triangulated(grid(200, 180, 0, true));  // 71,640 faces
  // (and faces with a repeated vertex, whose stars are none, and a face repeated)
  for (std::uint32_t i = 0; i < 50; ++i) {
    g.faces.push_back({i * 601, i * 601, i * 601 + 1});
    g.faces.push_back({i * 613 + 7, i * 613 + 9, i * 613 + 7});
    g.faces.push_back(g.faces[i * 1301]);
  }
  const std::string paths[] = {s.write("shuffled.ply", ply_float(with_vertices_shuffled(g, 5))),
                               s.write("both.ply", ply_float(faces_shuffled(with_vertices_shuffled(g, 9), 4))),
                               s.write("double.ply", ply_ascii(with_vertices_shuffled(g, 6)))};
  constexpr std::size_t kMemory = std::size_t(1) << 20;  // the corners' sort: 0.66 MiB, 57,000 corners
  for (const std::string& path : paths)
    for (std::size_t range_bytes : {std::size_t(0), std::size_t(100) << 10, std::size_t(1)}) {
      SCOPED_TRACE(path + " " + std::to_string(range_bytes));
      IngestResult r[4];
      std::vector<Triangle> streamed[2];
      // by ranges (renumbered), by the sorts, by ranges on one thread, by ranges not renumbered
      for (int way = 0; way < 4; ++way) {
        std::optional<tbb::global_control> one;
        if (way == 2) one.emplace(tbb::global_control::max_allowed_parallelism, 1);
        TempDir tmp("", "metro-ranges");
        IngestOptions o;
        o.memory_bytes = kMemory;
        o.build_store = true;
        o.no_vertex_ranges = way == 1;
        o.no_renumbering = way == 3;
        o.vertex_range_bytes = range_bytes;
        r[way] = ingest_mesh(path, o, tmp);
        if (range_bytes == 0 && way < 2)
          stream_faces(path, way == 0 ? kMemory : std::size_t(1) << 30, tmp, Control(),
                       [&](std::uint32_t, const Face&, const Triangle& t) { streamed[way].push_back(t); });
      }
      const std::uint64_t ranges = r[0].timing.vertex_ranges;
      if (range_bytes == 0) {
        EXPECT_EQ(ranges, 1u);
      } else if (range_bytes == 1) {
        EXPECT_EQ(ranges, 0u);
      } else {
        EXPECT_GE(ranges, 4u);
      }
      EXPECT_EQ(r[1].timing.vertex_ranges, 0u);
      EXPECT_EQ(r[2].timing.vertex_ranges, ranges);
      // (renumbered, a range's vertices take 8 bytes more: more ranges in a small budget)
      EXPECT_EQ(r[3].timing.vertex_ranges > 1, ranges > 1);
      EXPECT_LE(r[3].timing.vertex_ranges, ranges);
      expect_same_stages(r[0], r[1], true);
      expect_same_stages(r[0], r[2]);
      expect_same_stages(r[3], r[1]);
      // Renumbered, a file with its faces in scan order settles its stars in the window (the
      // sorts and the ranges not renumbered: none, its vertices being shuffled); one with
      // its faces shuffled too, hardly any.
      const std::uint64_t corners = 3 * g.faces.size();
      EXPECT_LT(r[1].timing.stars_in_window, corners / 10);
      if (ranges > 0 && path != paths[1]) {
        EXPECT_GT(r[0].timing.stars_in_window, corners * 9 / 10);
      } else {
        EXPECT_LT(r[0].timing.stars_in_window, corners / 10);
      }
      ASSERT_EQ(streamed[0].size(), streamed[1].size());
      EXPECT_TRUE(streamed[0].empty() ||
                  std::memcmp(streamed[0].data(), streamed[1].data(), streamed[0].size() * sizeof(Triangle)) == 0);
    }
}

// The stars in memory take their positions from the first pass's vertex window when it
// holds every vertex (1 GiB), else from a second read of the vertex file (8 MiB: a window
// of 4,096 vertices, the stars still in memory), or a soup's welded vertices; without a
// store, every corner in the window, the faces' pass runs on blocks with no pipeline. Each
// gives the statistics of the stars' sort and the pipeline, to the bit, on a bumpy grid
// (crease edges) with holes cut in it (boundary edges), shuffled and in order, indexed
// and as a soup.
TEST(Ingest, TheStarsInMemoryAndTheFacesWithoutAPipelineGiveTheSortsBits) {
  Scratch s;
  PolyMesh g = triangulated(grid(140, 120, 0, true));  // 17,061 vertices
  PolyMesh holed = g;
  holed.faces.clear();
  for (std::size_t f = 0; f < g.faces.size(); ++f)
    if (f % 97 != 5 && f % 1013 > 3) holed.faces.push_back(g.faces[f]);
  const std::string inputs[] = {s.write("holed.ply", ply_float(holed)),
                                s.write("shuffled.ply", ply_float(with_vertices_shuffled(holed, 11))),
                                s.write("holed.stl", stl_binary(holed))};
  for (const std::string& path : inputs) {
    SCOPED_TRACE(path);
    std::string reference;
    for (std::size_t memory : {std::size_t(1) << 30, std::size_t(8) << 20})
      for (bool store : {false, true})
        for (bool sorted : {true, false}) {
          SCOPED_TRACE(std::to_string(memory) + (store ? " store" : "") + (sorted ? " sorted" : " in memory"));
          TempDir tmp("", "metro-stars");
          IngestOptions o;
          o.memory_bytes = memory;
          o.build_store = store;
          o.force_sorted_stars = sorted;
          const IngestResult r = ingest_mesh(path, o, tmp);
          EXPECT_GT(r.stats.boundary_edges, 100u);
          EXPECT_GT(r.stats.feature_edge_length, 0.0);
          if (reference.empty()) reference = r.stats.to_json();
          EXPECT_EQ(r.stats.to_json(), reference);
        }
  }
}

// The sorted stars carry no edge lengths: a feature edge's length comes from the range of
// vertices slid along the stars when its higher end is there (the grid in row order),
// else from a join with the vertex file (shuffled, or the soup's welded vertices, in
// position order: ingest.cpp, feature_lengths). With a crease angle of 0.5 degrees many
// edges of a bumpy grid are features, and fins on it give non-manifold edges; under 8 MiB
// the features' sort spills. The length must be the stars in memory's, which take it from
// every vertex's position, to the bit.
TEST(Ingest, TheSortedStarsJoinTheFeatureLengthsWithTheVertices) {
  Scratch s;
  PolyMesh g = triangulated(grid(150, 130, 0, true));
  const std::size_t faces = g.faces.size();
  for (std::size_t f = 0; f < faces; f += 211) {  // a fin on the edge of face f's first two corners
    g.vertices.push_back(g.vertices[g.faces[f][0]] + Vec3{0, 0, 0.37});
    g.faces.push_back({g.faces[f][0], g.faces[f][1], static_cast<std::uint32_t>(g.vertices.size() - 1)});
  }
  const std::string inputs[] = {s.write("fins.ply", ply_float(g)),
                                s.write("fins_shuffled.ply", ply_float(with_vertices_shuffled(g, 3))),
                                s.write("fins.stl", stl_binary(g))};
  for (const std::string& path : inputs)
    for (double crease : {0.5, 30.0}) {
      SCOPED_TRACE(path + " " + std::to_string(crease));
      MeshStats st[2];
      for (int sorted = 0; sorted < 2; ++sorted) {
        TempDir tmp("", "metro-features");
        IngestOptions o;
        o.memory_bytes = std::size_t(8) << 20;
        o.crease_angle = crease;
        o.force_sorted_stars = sorted == 1;
        st[sorted] = ingest_mesh(path, o, tmp).stats;
      }
      EXPECT_GT(st[1].non_manifold_edges, 100u);
      EXPECT_GT(st[1].feature_edge_length, 0.0);
      EXPECT_EQ(st[1].to_json(), st[0].to_json());
      EXPECT_EQ(st[1].feature_edge_length, st[0].feature_edge_length);
    }
}

// The star window (src/ingest/star_window.h) settles the stars of the vertices whose
// corners all lag little behind the faces' front in the faces' pass, the sort the others'.
// Every way a star can take: all local (a bumpy grid in row order, with fins, holes, a
// repeated face and a degenerate one), local and nonlocal mixed (a narrow grid's rows lag
// less than the star window, a wide one's more), a strip (the front a vertex a face: many
// settlings, the ring of positions reused), the held records spilled to the sort (a tiny
// memory), and a second grid in reverse after the first (the front jumps by the whole
// grid in one face); with crease angles that make many feature edges or few. In each, the
// same statistics as every star through the sort and as the stars in memory, to the bit.
TEST(Ingest, TheStarWindowSettlesTheLocalStarsAsTheSortDoes) {
  Scratch s;
  // A bumpy grid in row order with a fin after every 97th face, its vertices numbered in
  // the order of their first corner (as a streaming mesh has them).
  auto rows = [](int nx, int ny, double z) {
    PolyMesh g = triangulated(grid(nx, ny, z, true));
    std::vector<std::vector<std::uint32_t>> faces;
    for (std::size_t f = 0; f < g.faces.size(); ++f) {
      faces.push_back(g.faces[f]);
      if (f % 97 != 0) continue;  // a fin on the edge of face f's first two corners
      g.vertices.push_back(g.vertices[g.faces[f][1]] + Vec3{0, 0, 0.37});
      faces.push_back({g.faces[f][0], g.faces[f][1], static_cast<std::uint32_t>(g.vertices.size() - 1)});
    }
    PolyMesh m;
    std::vector<std::uint32_t> to(g.vertices.size(), ~0u);
    for (auto& f : faces) {
      for (auto& v : f) {
        if (to[v] == ~0u) {
          to[v] = static_cast<std::uint32_t>(m.vertices.size());
          m.vertices.push_back(g.vertices[v]);
        }
        v = to[v];
      }
      m.faces.push_back(f);
    }
    return m;
  };
  auto append = [](PolyMesh& a, const PolyMesh& b, bool reversed) {
    const std::uint32_t base = static_cast<std::uint32_t>(a.vertices.size());
    a.vertices.insert(a.vertices.end(), b.vertices.begin(), b.vertices.end());
    const std::size_t at = a.faces.size();
    for (auto f : b.faces) {
      for (auto& v : f) v += base;
      a.faces.push_back(f);
    }
    if (reversed) std::reverse(a.faces.begin() + static_cast<std::ptrdiff_t>(at), a.faces.end());
  };
  PolyMesh local = rows(150, 130, 0);
  local.faces.erase(local.faces.begin() + 4000, local.faces.begin() + 4100);  // a hole
  local.faces.push_back(local.faces[7000]);                                   // a repeated face
  local.faces.insert(local.faces.begin() + 9000, {local.faces[9000][0], local.faces[9000][0], local.faces[9000][1]});
  PolyMesh mixed = rows(40, 400, 0);
  append(mixed, rows(600, 8, 1), false);
  PolyMesh strip = rows(20000, 1, 0);
  PolyMesh jump = rows(60, 300, 0);
  append(jump, rows(30, 220, 1), true);
  struct Case {
    std::string name;
    const PolyMesh& mesh;
    std::uint64_t window;  // the star window's lag (0: the budget's)
    std::size_t bytes;     // its memory (0: the budget's)
  };
  const PolyMesh wide = rows(800, 30, 0);
  const Case cases[] = {{"local", local, 0, 0},  {"mixed", mixed, 300, 0}, {"strip", strip, 0, 0},
                        {"spilled", wide, 0, 1}, {"jump", jump, 2000, 0}};
  for (const Case& c : cases)
    for (double crease : {0.5, 30.0}) {
      SCOPED_TRACE(c.name + " " + std::to_string(crease));
      const std::string path = s.write(c.name + ".ply", ply_float(c.mesh));
      IngestResult r[3];
      for (int way = 0; way < 3; ++way) {  // the star window, every star sorted, in memory
        TempDir tmp("", "metro-star-window");
        IngestOptions o;
        o.memory_bytes = way == 2 ? std::size_t(1) << 30 : std::size_t(8) << 20;
        o.crease_angle = crease;
        o.force_sorted_stars = way < 2;
        o.no_star_window = way == 1;
        o.star_window = c.window;
        o.star_window_bytes = c.bytes;
        r[way] = ingest_mesh(path, o, tmp);
      }
      const std::uint64_t records = r[0].timing.stars_in_window;
      EXPECT_GT(records, 0u);
      EXPECT_LE(records, 3 * r[0].stats.faces);
      EXPECT_EQ(r[1].timing.stars_in_window, 0u);
      if (c.name == "local" || c.name == "strip") {
        EXPECT_GT(records, 3 * r[0].stats.faces - 400);
      } else {  // (mixed, spilled, jump: some stars sorted)
        EXPECT_LT(records, 3 * r[0].stats.faces - 3000);
      }
      EXPECT_GT(r[0].stats.non_manifold_edges, 20u);
      EXPECT_GT(r[0].stats.feature_edge_length, 0.0);
      for (int way = 1; way < 3; ++way) {
        EXPECT_EQ(r[0].stats.to_json(), r[way].stats.to_json()) << way;
        EXPECT_EQ(r[0].stats.feature_edge_length, r[way].stats.feature_edge_length) << way;
        EXPECT_EQ(r[0].stats.max_vertex_faces, r[way].stats.max_vertex_faces) << way;
        EXPECT_EQ(r[0].stats.busiest_vertex, r[way].stats.busiest_vertex) << way;
      }
    }
}

// The vertex window (src/ingest/vertex_window.h) dereferences the corners near the faces'
// front with no sort, the sort the others: a grid in row order finds every corner in a
// window of a fifth of its vertices, the same grid with its vertices shuffled a part of
// them, a file whose faces come before its vertices few; in every case the statistics
// and the store are those of a budget whose window holds every vertex.
TEST(Ingest, TheVertexWindowTakesTheLocalCornersAndTheSortTheRest) {
  Scratch s;
  const PolyMesh ordered = triangulated(grid(200, 150, 0, true));  // 30,351 vertices
  PolyMesh shuffled = ordered;
  {
    std::vector<std::uint32_t> to(ordered.vertices.size());
    for (std::uint32_t i = 0; i < to.size(); ++i) to[i] = i;
    std::mt19937 rng(5);
    std::shuffle(to.begin(), to.end(), rng);
    for (std::size_t i = 0; i < to.size(); ++i) shuffled.vertices[to[i]] = ordered.vertices[i];
    for (auto& f : shuffled.faces)
      for (auto& v : f) v = to[v];
  }
  std::string faces_first = ply_ascii(ordered);
  {
    // The same file with its face element (and the faces' lines) before the vertices'.
    const std::size_t head = faces_first.find("end_header\n") + 11, nv = ordered.vertices.size();
    std::istringstream in(faces_first.substr(head));
    std::string line, vertices, faces;
    for (std::size_t i = 0; std::getline(in, line); ++i) (i < nv ? vertices : faces) += line + "\n";
    std::string header = faces_first.substr(0, head);
    const std::size_t ev = header.find("element vertex"), ef = header.find("element face"),
                      end = header.find("end_header");
    faces_first = header.substr(0, ev) + header.substr(ef, end - ef) + header.substr(ev, ef - ev) + "end_header\n" +
                  faces + vertices;
  }
  const std::uint64_t corners = 3 * ordered.faces.size();
  struct Case {
    std::string path;
    bool all_local;  // every corner in a window of 6% of a 2 MiB budget (5,242 vertices)
  } cases[] = {{s.write("ordered.ply", ply_float(ordered)), true},
               {s.write("shuffled.ply", ply_float(shuffled)), false},
               {s.write("ordered.obj", obj(ordered)), true},
               {s.write("faces_first.ply", faces_first), false}};
  for (const Case& c : cases) {
    SCOPED_TRACE(c.path);
    std::string json[2];
    std::vector<StoredTriangle> tris[2];
    std::uint64_t in_window[2];
    const std::size_t budgets[2] = {std::size_t(1) << 30, std::size_t(2) << 20};
    for (int b = 0; b < 2; ++b) {
      TempDir tmp("", "metro-window");
      IngestOptions o;
      o.memory_bytes = budgets[b];
      o.build_store = true;
      IngestResult r = ingest_mesh(c.path, o, tmp);
      json[b] = r.stats.to_json();
      r.store->read(0, r.store->size(), tris[b]);
      in_window[b] = r.timing.corners_in_window;
    }
    EXPECT_EQ(json[0], json[1]);
    ASSERT_EQ(tris[0].size(), tris[1].size());
    EXPECT_EQ(std::memcmp(tris[0].data(), tris[1].data(), tris[0].size() * sizeof(StoredTriangle)), 0);
    // Each face's corners where the file put them.
    const PolyMesh& m = c.path.find("shuffled") != std::string::npos ? shuffled : ordered;
    std::size_t wrong = 0;
    for (const StoredTriangle& t : tris[1])
      for (int k = 0; k < 3; ++k) {
        const Vec3& p = m.vertices[m.faces[t.face][static_cast<std::size_t>(k)]];
        const Vec3 q = {static_cast<float>(p.x), static_cast<float>(p.y), static_cast<float>(p.z)};
        if (!(t.v[k] == q)) ++wrong;
      }
    EXPECT_EQ(wrong, 0u);
    if (c.path.find("faces_first") != std::string::npos) {
      // (only corners of vertices read in the faces' last chunk: the others are not yet read)
      EXPECT_LT(in_window[0], corners / 2);
      EXPECT_LT(in_window[1], corners / 2);
      continue;
    }
    EXPECT_EQ(in_window[0], corners);
    if (c.all_local)
      EXPECT_EQ(in_window[1], corners);
    else {
      EXPECT_GT(in_window[1], 0u);
      EXPECT_LT(in_window[1], corners / 2);
    }
  }
  // The faces-first file is the same mesh.
  MeshStats a = stats_of(cases[0].path), b = stats_of(cases[3].path);
  b.file = a.file;
  b.format = a.format;
  EXPECT_EQ(a.to_json(), b.to_json());
}

TEST(Ingest, StoreHoldsEveryFaceOnceInMortonOrder) {
  Scratch s;
  std::string path = s.write("g.ply", ply_little_endian_camera_zyx(grid(30, 20, 0, true)));
  for (bool to_file : {false, true}) {
    TempDir tmp("", "metro-store");
    IngestOptions o;
    o.build_store = true;
    o.force_store_file = to_file;
    IngestResult r = ingest_mesh(path, o, tmp);
    ASSERT_TRUE(r.store);
    EXPECT_EQ(r.store->in_memory(), !to_file);
    EXPECT_TRUE(r.store->float_coords());
    ASSERT_EQ(r.store->size(), r.stats.faces);
    std::vector<StoredTriangle> t;
    r.store->read(0, r.store->size(), t);
    std::set<std::uint32_t> ids;
    std::uint64_t last = 0;
    for (const auto& tri : t) {
      ids.insert(tri.face);
      std::uint64_t k = morton_key((tri.v[0] + tri.v[1] + tri.v[2]) / 3.0, r.stats.bbox);
      EXPECT_GE(k, last);
      last = k;
    }
    EXPECT_EQ(ids.size(), r.stats.faces);
  }
}

// Every mesh of ../shared/datasets: the counts of its README, and the properties the
// issue names.
TEST(Ingest, RealScansMatchTheirReadme) {
  if (!have_datasets()) GTEST_SKIP();
  std::ifstream readme(datasets() + "/README.md");
  std::string line;
  int checked = 0;
  while (std::getline(readme, line)) {
    // Table rows: "| path.ply | V | F | ..." (split by hand: std::regex recurses on long lines).
    std::vector<std::string> cells;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, '|')) cells.push_back(cell);
    if (cells.size() < 5 || cells[1].size() < 6) continue;
    auto trim = [](std::string t) {
      t.erase(0, t.find_first_not_of(' '));
      t.erase(t.find_last_not_of(' ') + 1);
      return t;
    };
    std::string file = trim(cells[1]), v = trim(cells[2]), f = trim(cells[3]);
    if (file.size() < 4 || file.compare(file.size() - 4, 4, ".ply") != 0 || v.empty() ||
        v.find_first_not_of("0123456789") != std::string::npos)
      continue;
    SCOPED_TRACE(file);
    MeshStats st = stats_of(datasets() + "/" + file);
    EXPECT_EQ(st.vertices, std::stoull(v));
    // A raw range image has no faces in the file (the README's F), and is read as its
    // grid's triangles (Readers.TheBunnysRangeImagesAreStanfordsTriangulations).
    if (line.find("range_grid") != std::string::npos) {
      EXPECT_GT(st.faces, 0u);
      ++checked;
      continue;
    }
    EXPECT_EQ(st.faces, std::stoull(f));
    std::smatch x;
    const std::string notes = cells.back();  // "unref V 25; dup F 87; ..."
    if (std::regex_search(notes, x, std::regex(R"(unref V (\d+))"))) {
      EXPECT_EQ(st.unreferenced_vertices, std::stoull(x[1]));
    }
    if (std::regex_search(notes, x, std::regex(R"(dup F (\d+))"))) {
      EXPECT_EQ(st.duplicate_faces, std::stoull(x[1]));
    }
    if (std::regex_search(notes, x, std::regex(R"(boundary E (\d+))"))) {
      EXPECT_EQ(st.boundary_edges, std::stoull(x[1]));
    }
    if (std::regex_search(notes, x, std::regex(R"(non-manifold E (\d+))"))) {
      EXPECT_EQ(st.non_manifold_edges, std::stoull(x[1]));
    }
    if (std::regex_search(notes, x, std::regex(R"(mis-oriented E (\d+))"))) {
      EXPECT_EQ(st.misoriented_edges, std::stoull(x[1]));
    }
    if (std::regex_search(notes, x, std::regex(R"(zero-area F (\d+))"))) {
      EXPECT_EQ(st.degenerate_faces, std::stoull(x[1]));
    }
    ++checked;
  }
  EXPECT_EQ(checked, 40);
  MeshStats bun = stats_of(datasets() + "/stanford_bunny/reconstruction/bun_zipper.ply");
  EXPECT_EQ(bun.boundary_edges, 223u);
  EXPECT_FALSE(bun.closed);
  EXPECT_FALSE(bun.volume.has_value());
  EXPECT_FALSE(stats_of(datasets() + "/stanford_bunny/reconstruction/bun_zipper_res2.ply").manifold);
  MeshStats dragon = stats_of(datasets() + "/stanford_dragon/dragon_vrip.ply");
  EXPECT_EQ(dragon.degenerate_faces, 108u);
  EXPECT_EQ(dragon.boundary_edges, 4270u);
}

}  // namespace
