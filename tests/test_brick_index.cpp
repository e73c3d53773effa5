// index/brick_index.cpp: bricks on disk answer exactly as the in-memory grid, bit for bit,
// for single queries, ranges and whole blocks of samples, and agree with Embree.

#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "helpers.h"
#include "metro/index/embree_index.h"
#include "metro/index/nearest_index.h"
#include "metro/ingest/ingest.h"
#include "metro/sampling/sample_faces.h"

using namespace metro;
using namespace metro::test;

namespace {

// A bumpy height field of 2 x 120 x 120 triangles: noisy enough that neighbouring answers
// come from different faces, large enough for many bricks under a small cache.
struct Fixture {
  Scratch s;
  IngestResult mesh;
  std::unique_ptr<NearestIndex> memory, bricks;
  Fixture() {
    const std::string path = s.write("bumps.ply", ply_float(triangulated(grid(120, 120, 0, true))));
    IngestOptions io;
    io.build_store = true;
    mesh = ingest_mesh(path, io, s.dir());
    memory = make_memory_index(*mesh.store, 2.0);
    // 48 kB of cache: bricks of a few hundred faces each.
    bricks = make_brick_index(*mesh.store, 2.0, 48 << 10, s.dir(), Control());
  }
};

std::vector<Vec3> random_points(std::size_t n, std::uint32_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-0.1, 1.1), z(-0.15, 0.15);
  std::vector<Vec3> p(n);
  for (auto& q : p) q = {u(rng), u(rng), z(rng)};
  return p;
}

TEST(BrickIndex, ManyBricksUnderASmallCache) {
  Fixture f;
  EXPECT_EQ(f.memory->parts(), 1u);
  EXPECT_GE(f.bricks->parts(), 16u);
  EXPECT_EQ(f.memory->cell_size(), f.bricks->cell_size());  // one lattice
}

TEST(BrickIndex, NearestIsTheGridsBitForBitAndEmbrees) {
  Fixture f;
  auto ms = f.memory->make_scratch(), bs = f.bricks->make_scratch();
  std::vector<StoredTriangle> all;
  f.mesh.store->read(0, static_cast<std::size_t>(f.mesh.store->size()), all);
  EmbreeIndex embree(all);
  NearestIndex::Hint mh, bh;
  std::uint64_t tested = 0;
  std::size_t reloads_before = f.bricks->loads();
  std::size_t at_features = 0;
  for (const Vec3& p : random_points(1500, 7)) {
    const NearestHit a = f.memory->nearest(p, mh, *ms, tested);
    const NearestHit b = f.bricks->nearest(p, bh, *bs, tested);
    ASSERT_EQ(a.d2, b.d2) << p.x << " " << p.y << " " << p.z;
    ASSERT_EQ(a.face, b.face);
    const NearestHit e = embree.nearest(p);
    ASSERT_NEAR(std::sqrt(a.d2), std::sqrt(e.d2), 1e-12);
    // The pseudo-normal (--sign-from reference) sums the faces at the point in one order,
    // the store's, in bricks as in the grid: the same bits.
    const Vec3 na = f.memory->pseudo_normal(a, mh, *ms), nb = f.bricks->pseudo_normal(b, bh, *bs);
    ASSERT_TRUE(na.x == nb.x && na.y == nb.y && na.z == nb.z) << p.x << " " << p.y << " " << p.z;
    if (a.feature != Feature::face) ++at_features;
  }
  EXPECT_GT(at_features, 300u);  // (hits on an edge or a corner: sums of several faces)
  EXPECT_GT(f.bricks->loads(), reloads_before);  // it did read bricks from disk
}

// A vertex of 240 faces (a wavy cone's apex, its faces in no order of space): its
// pseudo-normal sums 240 terms, whose rounding depends on their order, and the bricks sum
// them in the store's order, as the grid does.
TEST(BrickIndex, AHighValenceVertexHasTheGridsPseudoNormal) {
  Scratch s;
  PolyMesh cone;
  constexpr std::uint32_t k = 240;
  cone.vertices.push_back({0, 0, 0.3});
  for (std::uint32_t i = 0; i < k; ++i) {
    const double a = 2 * M_PI * i / k;
    cone.vertices.push_back({std::cos(a), std::sin(a), 0.05 * std::sin(7.0 * a)});
  }
  for (std::uint32_t i = 0; i < k; ++i) cone.faces.push_back({0, 1 + i, 1 + (i + 1) % k});
  cone = faces_shuffled(cone, 5);
  IngestOptions io;
  io.build_store = true;
  const IngestResult mesh = ingest_mesh(s.write("cone.ply", ply_float(cone)), io, s.dir());
  const auto memory = make_memory_index(*mesh.store, 2.0);
  const auto bricks = make_brick_index(*mesh.store, 2.0, 8 << 10, s.dir(), Control());
  auto ms = memory->make_scratch(), bs = bricks->make_scratch();
  std::uint64_t tested = 0;
  std::size_t at_apex = 0;
  for (const Vec3& p : {Vec3{0, 0, 0.5}, Vec3{0.001, -0.002, 0.6}, Vec3{-0.003, 0.001, 0.45}}) {
    NearestIndex::Hint mh, bh;
    const NearestHit a = memory->nearest(p, mh, *ms, tested), b = bricks->nearest(p, bh, *bs, tested);
    ASSERT_EQ(a.d2, b.d2);
    ASSERT_EQ(a.face, b.face);
    if (a.feature == Feature::face) continue;
    ++at_apex;
    const Vec3 na = memory->pseudo_normal(a, mh, *ms), nb = bricks->pseudo_normal(b, bh, *bs);
    EXPECT_TRUE(na.x == nb.x && na.y == nb.y && na.z == nb.z) << na.x - nb.x << " " << na.y - nb.y;
  }
  EXPECT_EQ(at_apex, 3u);
}

TEST(BrickIndex, RangesAreTheGridsBitForBit) {
  Fixture f;
  auto ms = f.memory->make_scratch(), bs = f.bricks->make_scratch();
  std::uint64_t tested = 0;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> r(0.0, 0.08);
  for (const Vec3& c : random_points(1000, 11)) {
    const double r2 = r(rng) * r(rng);
    std::vector<NearestIndex::Candidate> a, b;
    f.memory->within(c, r2, a, *ms, tested);
    f.bricks->within(c, r2, b, *bs, tested);
    auto key = [&](const NearestIndex& index, const std::vector<NearestIndex::Candidate>& v, NearestIndex::Scratch& s) {
      // The face ids through the index's own test (a candidate is a local index of its part).
      std::vector<std::pair<double, std::uint32_t>> out;
      for (const auto& cand : v) {
        NearestHit h;
        index.test(c, cand, h, s);
        out.push_back({cand.d2, h.face});
      }
      std::sort(out.begin(), out.end());
      return out;
    };
    ASSERT_EQ(key(*f.memory, a, *ms), key(*f.bricks, b, *bs));
  }
}

TEST(BrickIndex, BlocksOfSamplesGiveTheGridsSignedErrors) {
  Fixture f;
  // The bumps sampled as the side loop does, shifted off the surface, against themselves.
  std::vector<StoredTriangle> faces;
  f.mesh.store->read(0, static_cast<std::size_t>(f.mesh.store->size()), faces);
  for (auto& t : faces)
    for (auto& v : t.v) v = v + Vec3{0.003, -0.002, 0.01};
  for (bool lattice : {true, false}) {
    SamplingParams sp;
    sp.h = 0.006;
    sp.montecarlo = !lattice;
    for (SignFrom sign : {SignFrom::pivot, SignFrom::reference}) {
      auto ms = f.memory->make_scratch(true), bs = f.bricks->make_scratch();
      std::uint64_t tested = 0;
      for (std::size_t f0 = 0; f0 < faces.size(); f0 += 64) {
        const std::size_t n = std::min<std::size_t>(64, faces.size() - f0);
        SampleBlock block;
        sample_block(faces.data() + f0, n, sp, block);
        const SampleBlockView view{faces.data() + f0, n, block.samples.data(), block.face_begin.data(),
                                   block.normals.data(), lattice, sp.h};
        std::vector<double> a(block.samples.size(), -1), b(block.samples.size(), -2);
        f.memory->signed_errors(view, sign, f.memory->cell_size() / 2, *ms, a.data(), tested);
        f.bricks->signed_errors(view, sign, f.bricks->cell_size() / 2, *bs, b.data(), tested);
        ASSERT_EQ(a, b) << "block at face " << f0 << (lattice ? " (lattice)" : " (random)");
      }
    }
  }
}

// Points located with a starting face each (the certified bound's centroids, from their
// parent part's best face) get the same errors and nearest faces as without one, in either
// index, whether the face given is near, far, or no face at all.
TEST(BrickIndex, PointsFromAStartingFaceGiveTheSameAnswers) {
  Fixture f;
  std::vector<Vec3> pts = random_points(150, 13);
  std::sort(pts.begin(), pts.end(), [](const Vec3& a, const Vec3& b) { return a.x < b.x; });  // a few bricks at a time
  std::mt19937 rng(5);
  for (SignFrom sign : {SignFrom::pivot, SignFrom::reference}) {
    for (const NearestIndex* index : {f.memory.get(), f.bricks.get()}) {
      auto s = index->make_scratch();
      const double tile = index->cell_size() / 2;
      std::uint64_t tested = 0;
      PointBatch plain;
      for (const Vec3& p : pts) plain.add(p, Vec3{0.1, -0.2, 1.0});
      plain.locate(*index, sign, tile, *s, tested);
      std::uint64_t cost[3] = {0, 0, 0};
      for (int kind = 0; kind < 3; ++kind) {
        PointBatch hinted;
        for (std::size_t i = 0; i < pts.size(); ++i) {
          // The answer itself, another point's anywhere, or none (part and local out of range).
          NearestHit near;
          if (kind == 0) near = plain.hits[i];
          if (kind == 1) near = plain.hits[std::uniform_int_distribution<std::size_t>(0, pts.size() - 1)(rng)];
          if (kind == 2) near.part = 1u << 30;
          hinted.add(pts[i], Vec3{0.1, -0.2, 1.0}, near);
        }
        const std::uint64_t before = tested;
        hinted.locate(*index, sign, tile, *s, tested);
        cost[kind] = tested - before;
        ASSERT_EQ(hinted.error, plain.error) << "kind " << kind;
        for (std::size_t i = 0; i < pts.size(); ++i) {
          ASSERT_EQ(hinted.hits[i].face, plain.hits[i].face) << "kind " << kind << " point " << i;
          ASSERT_EQ(hinted.hits[i].d2, plain.hits[i].d2);
        }
      }
      // The starting faces are used: starting from the answer tests fewer faces than from none.
      EXPECT_LT(cost[0], cost[2]);
      EXPECT_GT(cost[0], 0u);
    }
  }
}

// Two patches 4,096 apart along x: the far one's bricks lie past 2,048 bricks an axis, so
// their Morton codes pass 31 bits, where the bricks' sort keys on the brick alone
// (radix_key in brick_index.cpp) and std::sort orders a brick's faces. The sort must still
// bring each brick's faces together, for the answers to be the grid's (a key of the face
// alone there fails this test).
TEST(BrickIndex, FarApartPatchesPastTheBricksShortKeys) {
  Scratch s;
  PolyMesh two = triangulated(grid(70, 70, 0, true));
  const std::size_t nv = two.vertices.size(), nf = two.faces.size();
  for (std::size_t v = 0; v < nv; ++v) {
    const Vec3& p = two.vertices[v];
    two.vertices.push_back({double(float(p.x + 4096.0)), p.y, p.z});
  }
  for (std::size_t f = 0; f < nf; ++f) {
    std::vector<std::uint32_t> g = two.faces[f];
    for (auto& i : g) i += static_cast<std::uint32_t>(nv);
    two.faces.push_back(g);
  }
  IngestOptions io;
  io.build_store = true;
  const IngestResult mesh = ingest_mesh(s.write("two.ply", ply_float(two)), io, s.dir());
  auto memory = make_memory_index(*mesh.store, 2.0);
  auto bricks = make_brick_index(*mesh.store, 2.0, 48 << 10, s.dir(), Control());
  ASSERT_GE(bricks->parts(), 4u);
  auto ms = memory->make_scratch(), bs = bricks->make_scratch();
  NearestIndex::Hint mh, bh;
  std::uint64_t tested = 0;
  std::vector<Vec3> pts = random_points(400, 21);
  for (std::size_t i = 0; i < pts.size(); i += 2) pts[i].x += 4096.0;  // half of them by the far patch
  pts.push_back({2048.0, 0.5, 0.0});  // and one between the two
  for (const Vec3& p : pts) {
    const NearestHit a = memory->nearest(p, mh, *ms, tested);
    const NearestHit b = bricks->nearest(p, bh, *bs, tested);
    ASSERT_EQ(a.d2, b.d2) << p.x << " " << p.y << " " << p.z;
    ASSERT_EQ(a.face, b.face);
  }
}

}  // namespace
