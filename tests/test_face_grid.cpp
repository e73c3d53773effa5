#include <gtest/gtest.h>

#include <oneapi/tbb/enumerable_thread_specific.h>
#include <oneapi/tbb/parallel_for.h>

#include <random>

#include "helpers.h"
#include "metro/index/embree_index.h"
#include "metro/index/face_grid.h"
#include "metro/ingest/ingest.h"

using namespace metro;
using namespace metro::test;

namespace {

std::vector<StoredTriangle> soup_of(const PolyMesh& m) {
  std::vector<StoredTriangle> t;
  for (std::size_t f = 0; f < m.faces.size(); ++f) {
    const auto& fc = m.faces[f];
    t.push_back({static_cast<std::uint32_t>(f), {m.vertices[fc[0]], m.vertices[fc[1]], m.vertices[fc[2]]}});
  }
  return t;
}

NearestHit brute(const std::vector<StoredTriangle>& t, const Vec3& p) {
  NearestHit best;
  for (std::uint32_t i = 0; i < t.size(); ++i) {
    ClosestPoint cp = closest_point(p, prepare_triangle(t[i].v[0], t[i].v[1], t[i].v[2]));
    if (cp.distance2 < best.d2 || (cp.distance2 == best.d2 && t[i].face < best.face)) {
      best.d2 = cp.distance2;
      best.face = t[i].face;
      best.local = i;
    }
  }
  return best;
}

Box3 bounds(const std::vector<StoredTriangle>& t) {
  Box3 b;
  for (const auto& x : t)
    for (const auto& v : x.v) b.add(v);
  return b;
}

TEST(FaceGrid, TriangleBoxOverlap) {
  const Vec3 c{0.5, 0.5, 0.5}, h{0.5, 0.5, 0.5};
  EXPECT_TRUE(triangle_box_overlap({0.2, 0.2, 0.2}, {0.3, 0.2, 0.2}, {0.2, 0.3, 0.2}, c, h));    // inside
  EXPECT_TRUE(triangle_box_overlap({-1, -1, 0.5}, {3, -1, 0.5}, {-1, 3, 0.5}, c, h));           // cuts through
  EXPECT_FALSE(triangle_box_overlap({2, 2, 2}, {3, 2, 2}, {2, 3, 2}, c, h));                    // far
  EXPECT_FALSE(triangle_box_overlap({1.2, 0, 0}, {2.5, 0, 0}, {1.2, 1.3, 1}, c, h));             // bbox overlaps, not the box
  EXPECT_FALSE(triangle_box_overlap({0.9, 1.6, 0.5}, {1.6, 0.9, 0.5}, {1.6, 1.6, 0.5}, c, h));  // near a corner, outside
  EXPECT_TRUE(triangle_box_overlap({1, 1, 1}, {2, 1, 1}, {1, 2, 1}, c, h));                     // touching a corner
}

// The separating-axis test as Akenine-Moller writes it, corners moved to the box's frame
// first: what CellOverlap computes in its own order, the triangle's terms once.
bool overlap_reference(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& center, const Vec3& half) {
  const Vec3 v[3] = {a - center, b - center, c - center};
  for (int k = 0; k < 3; ++k) {
    double lo = std::min({v[0][k], v[1][k], v[2][k]}), hi = std::max({v[0][k], v[1][k], v[2][k]});
    if (lo > half[k] || hi < -half[k]) return false;
  }
  const Vec3 e[3] = {v[1] - v[0], v[2] - v[1], v[0] - v[2]};
  const Vec3 n = cross(e[0], e[1]);
  if (std::fabs(dot(n, v[0])) > half.x * std::fabs(n.x) + half.y * std::fabs(n.y) + half.z * std::fabs(n.z)) return false;
  for (const Vec3& ed : e)
    for (const Vec3& axis : {Vec3{0, -ed.z, ed.y}, Vec3{ed.z, 0, -ed.x}, Vec3{-ed.y, ed.x, 0}}) {
      double p0 = dot(axis, v[0]), p1 = dot(axis, v[1]), p2 = dot(axis, v[2]);
      double r = half.x * std::fabs(axis.x) + half.y * std::fabs(axis.y) + half.z * std::fabs(axis.z);
      if (std::min({p0, p1, p2}) > r || std::max({p0, p1, p2}) < -r) return false;
    }
  return true;
}

// One CellOverlap per triangle against a lattice of cells around it, as the grid uses it:
// the same verdict as the reference for every cell (random coordinates put no case on a
// tie), with both verdicts occurring often; near the origin and a million units away from
// it, as georeferenced scans are.
TEST(FaceGrid, CellOverlapAgreesWithTheSeparatingAxisTest) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  const Vec3 half{0.25, 0.25, 0.25};
  std::uint64_t in = 0, out = 0;
  for (int t = 0; t < 6000; ++t) {
    const double s = t % 3 == 0 ? 0.2 : (t % 3 == 1 ? 1.0 : 3.0);
    const Vec3 off = t % 2 == 0 ? Vec3{} : Vec3{1048576.0, -2097152.0, 262144.0};  // cell-aligned
    const Vec3 a = off + Vec3{u(rng), u(rng), u(rng)};
    const Vec3 b = a + Vec3{u(rng), u(rng), u(rng)} * s;
    const Vec3 c = t % 7 == 0 ? a + (b - a) * 0.3 + Vec3{u(rng), u(rng), u(rng)} * 1e-9 : a + Vec3{u(rng), u(rng), u(rng)} * s;
    const CellOverlap overlaps(a, b, c, half);
    for (int z = -6; z < 6; ++z)
      for (int y = -6; y < 6; ++y)
        for (int x = -6; x < 6; ++x) {
          const Vec3 ctr = off + Vec3{(x + 0.5) * 0.5, (y + 0.5) * 0.5, (z + 0.5) * 0.5};
          const bool want = overlap_reference(a, b, c, ctr, half);
          ASSERT_EQ(overlaps(ctr), want) << "triangle " << t << " cell " << x << " " << y << " " << z;
          ASSERT_EQ(triangle_box_overlap(a, b, c, ctr, half), want);
          (want ? in : out) += 1;
        }
  }
  EXPECT_GT(in, 30000u);
  EXPECT_GT(out, 300000u);
}

// Random triangles of varied sizes, slivers and degenerate ones; queries near and far.
TEST(FaceGrid, AgreesWithBruteForceAndEmbree) {
  std::mt19937_64 rng(2024);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<StoredTriangle> t;
  for (std::uint32_t i = 0; i < 3000; ++i) {
    Vec3 a{u(rng), u(rng), u(rng) * 0.2};
    double s = i % 50 == 0 ? 0.5 : 0.03;
    Vec3 b = a + Vec3{s * u(rng), s * u(rng), 0.01 * u(rng)}, c = a + Vec3{s * u(rng), s * u(rng), 0.01 * u(rng)};
    if (i % 97 == 0) c = a + (b - a) * 0.5;  // zero area
    if (i % 89 == 0) c = b;                  // coincident corners
    t.push_back({i * 7 % 3001, {a, b, c}});
  }
  const Box3 box = bounds(t);
  FaceGrid grid(t, box.lo, choose_cell_size(t, 2.0));
  EmbreeIndex embree(t);
  auto scratch = grid.make_scratch();
  std::uint64_t tested = 0;
  std::uint32_t hint = std::numeric_limits<std::uint32_t>::max();
  for (int q = 0; q < 4000; ++q) {
    Vec3 p = q % 5 == 0 ? Vec3{-3 + 7 * u(rng), -3 + 7 * u(rng), -3 + 7 * u(rng)}  // far, outside the grid
                        : Vec3{u(rng), u(rng), u(rng) * 0.3};
    NearestHit g;
    grid.nearest(p, hint, g, *scratch, tested);
    hint = q % 3 ? g.local : std::numeric_limits<std::uint32_t>::max();  // with and without a hint
    NearestHit b = brute(t, p), e = embree.nearest(p);
    ASSERT_EQ(g.d2, b.d2) << q;
    ASSERT_EQ(g.face, b.face) << q;  // ties go to the lowest face id
    ASSERT_EQ(e.d2, b.d2) << q;
    ASSERT_EQ(e.face, b.face) << q;
  }
}

TEST(FaceGrid, WithinFindsExactlyTheFacesInRange) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<StoredTriangle> t;
  for (std::uint32_t i = 0; i < 2000; ++i) {
    Vec3 a{u(rng), u(rng), u(rng)};
    t.push_back({i, {a, a + Vec3{0.05 * u(rng), 0.05 * u(rng), 0.01}, a + Vec3{0.02, 0.05 * u(rng), 0.05 * u(rng)}}});
  }
  FaceGrid grid(t, bounds(t).lo, choose_cell_size(t));
  auto s = grid.make_scratch();
  for (double r : {0.01, 0.05, 0.2, 2.0}) {
    Vec3 c{u(rng), u(rng), u(rng)};
    std::vector<FaceGrid::RangeHit> hits;
    std::uint64_t tested = 0;
    grid.within(c, r * r, hits, *s, tested);
    std::size_t expected = 0;
    for (const auto& x : t) expected += closest_point(c, prepare_triangle(x.v[0], x.v[1], x.v[2])).distance2 <= r * r;
    EXPECT_EQ(hits.size(), expected) << r;
  }
}

TEST(FaceGrid, RegionKeepsOnlyItsCells) {
  std::vector<StoredTriangle> t = soup_of(triangulated(grid(20, 20)));
  const double cell = 0.05;
  Box3 left;
  left.lo = {0, 0, -1};
  left.hi = {0.5, 1, 1};
  FaceGrid whole(t, {0, 0, 0}, cell), half(t, {0, 0, 0}, cell, left);
  EXPECT_LT(half.cells(), whole.cells());
  EXPECT_GT(half.cells(), whole.cells() / 3);
}

// The real scans: grid against Embree on random points around each (the issue asks a
// million a scan; bench/grid_vs_embree does that, CI takes 100 000 to stay quick).
TEST(FaceGrid, RealScansAgreeWithEmbree) {
  if (!have_datasets()) GTEST_SKIP();
  const char* scans[] = {"stanford_bunny/reconstruction/bun_zipper.ply", "stanford_bunny/reconstruction/bun_zipper_res4.ply",
                         "stanford_dragon/dragon_vrip_res3.ply", "meshlab_samples/rangemaps/lato000.ply",
                         "stanford_bunny/scans_triangulated_aligned/bun045.ply", "other_scans/nefertiti_100k.ply",
                         "other_scans/lucy_15k.ply", "meshlab_samples/screwdriver.ply"};
  for (const char* s : scans) {
    SCOPED_TRACE(s);
    TempDir tmp("", "metro-grid");
    IngestOptions io;
    io.build_store = true;
    IngestResult r = ingest_mesh(datasets() + "/" + s, io, tmp);
    std::vector<StoredTriangle> t;
    r.store->read(0, r.store->size(), t);
    FaceGrid grid(t, r.stats.bbox.lo, choose_cell_size(t, 2.0));
    EmbreeIndex embree(t);
    const int n = 100000;
    std::vector<double> gd(n), ed(n);
    tbb::enumerable_thread_specific<FaceGrid::ScratchPtr> scratch([&] { return grid.make_scratch(); });
    const Box3 b = r.stats.bbox;
    const double diag = b.diagonal();
    tbb::parallel_for(0, n, [&](int q) {
      std::mt19937_64 rng(static_cast<std::uint64_t>(q) * 7919 + 1);
      std::uniform_real_distribution<double> u(0, 1);
      Vec3 p;
      if (q % 2) {  // anywhere in the box grown by 10%
        p = b.lo + Vec3{u(rng) * b.size().x, u(rng) * b.size().y, u(rng) * b.size().z} * 1.2 - b.size() * 0.1;
      } else {  // near the surface: a random corner pushed off by up to 1% of the diagonal
        const auto& tri = t[rng() % t.size()];
        p = tri.v[rng() % 3] + Vec3{u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5} * (0.02 * diag);
      }
      auto& sc = scratch.local();
      NearestHit h;
      std::uint64_t tested = 0;
      grid.nearest(p, std::numeric_limits<std::uint32_t>::max(), h, *sc, tested);
      gd[q] = std::sqrt(h.d2);
      ed[q] = std::sqrt(embree.nearest(p).d2);
    });
    double worst = 0;
    for (int q = 0; q < n; ++q) worst = std::max(worst, std::fabs(gd[q] - ed[q]) / std::max(ed[q], 1e-300));
    EXPECT_LE(worst, 1e-12);
  }
}

TEST(FaceGrid, PseudoNormalOnEdgesAndVertices) {
  PolyMesh c = cube();
  std::vector<StoredTriangle> t = soup_of(c);
  FaceGrid grid(t, {-0.5, -0.5, -0.5}, 0.3);
  auto s = grid.make_scratch();
  std::uint64_t tested = 0;
  auto pn = [&](Vec3 p) {
    NearestHit h;
    grid.nearest(p, std::numeric_limits<std::uint32_t>::max(), h, *s, tested);
    Vec3 n = grid.pseudo_normal(h, *s);
    return std::make_pair(h, n / norm(n));
  };
  auto [hv, nv] = pn({1.2, 1.3, 1.25});  // beyond the corner (1,1,1)
  EXPECT_TRUE(hv.feature == Feature::vertex0 || hv.feature == Feature::vertex1 || hv.feature == Feature::vertex2);
  EXPECT_NEAR(nv.x, 1 / std::sqrt(3.0), 1e-12);
  EXPECT_NEAR(nv.y, 1 / std::sqrt(3.0), 1e-12);
  auto [he, ne] = pn({0.5, 1.2, 1.2});  // beyond the edge y = z = 1
  EXPECT_NEAR(ne.x, 0, 1e-12);
  EXPECT_NEAR(ne.y, 1 / std::sqrt(2.0), 1e-12);
  EXPECT_NEAR(ne.z, 1 / std::sqrt(2.0), 1e-12);
  auto [hf, nf] = pn({0.3, 0.4, -0.5});
  EXPECT_EQ(hf.feature, Feature::face);
  EXPECT_NEAR(nf.z, -1, 1e-12);
}

}  // namespace
