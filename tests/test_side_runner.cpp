// compare/side_runner.cpp: one side's loop — chunks planned, committed in order and
// resumed, the same bits whatever the chunking, threads or index, and cancellation.

#include <gtest/gtest.h>
#include <oneapi/tbb/global_control.h>

#include <atomic>
#include <random>

#include "compare/vertex_pass.h"
#include "helpers.h"
#include "metro/compare/side_runner.h"
#include "metro/ingest/ingest.h"

using namespace metro;
using namespace metro::test;

namespace {

// Keeps every chunk; `resume_from` pretends that an earlier run committed that many.
class Keep final : public ChunkSink {
public:
  std::vector<ChunkSamples> chunks;
  std::vector<ChunkRange> planned;
  std::uint64_t resume_from = 0;
  SideAccumulator resumed;
  int flushes = 0;
  std::uint64_t committed(Side) const override { return resume_from; }
  SideAccumulator committed_accumulator(Side) const override { return resumed; }
  std::vector<ChunkRange> plan(Side, std::vector<ChunkRange> p) override {
    planned = p;
    return p;
  }
  void write(ChunkSamples&& c) override { chunks.push_back(std::move(c)); }
  void flush() override { ++flushes; }
};

struct Pair {
  Scratch s;
  IngestResult a, b;
  explicit Pair(int sphere_levels = 3) {
    IngestOptions io;
    io.build_store = true;
    // A coarse sphere just outside a finer one: every sample near the other mesh.
    a = ingest_mesh(s.write("a.ply", ply_float(icosphere(3, 0.72))), io, s.dir());
    b = ingest_mesh(s.write("b.ply", ply_float(icosphere(sphere_levels, 0.7))), io, s.dir());
  }
  SideResult run(const CompareOptions& o, std::uint64_t memory, ChunkSink* sink, const Control& ctl = Control()) {
    SideSpec spec;
    spec.h = 0.01;
    spec.diagonal = a.stats.bbox_diagonal;
    return run_side(*a.store, *b.store, spec, o, plan_memory(memory), s.dir(), ctl, sink);
  }
};

CompareOptions options() {
  CompareOptions o;
  o.mesh_a = "a.ply";
  o.mesh_b = "b.ply";
  return o;
}

TEST(SideRunner, ChunksCoverThePivotInOrderAndAddUp) {
  Pair p;
  Keep sink;
  // 8 MB: a chunk share of 400 kB, so several chunks.
  const SideResult r = p.run(options(), 8 << 20, &sink);
  ASSERT_GT(sink.chunks.size(), 2u);
  EXPECT_EQ(r.chunks, sink.chunks.size());
  std::uint64_t next_face = 0, samples = 0;
  SideAccumulator sum;
  BoundStats bounds;
  for (std::size_t k = 0; k < sink.chunks.size(); ++k) {
    const ChunkSamples& c = sink.chunks[k];
    EXPECT_EQ(c.index, k);
    EXPECT_EQ(c.range.first, next_face);
    next_face += c.range.count;
    samples += c.samples.size();
    EXPECT_EQ(c.samples.position.size(), 3 * c.samples.size());
    EXPECT_EQ(c.samples.raster.size(), 2 * c.samples.size());
    EXPECT_EQ(c.samples.weight.size(), c.samples.size());
    EXPECT_EQ(c.accumulator.samples(), c.samples.size());
    // Faces in store order, each with its samples' count.
    std::uint64_t counted = 0;
    for (std::uint32_t n : c.faces.count) counted += n;
    EXPECT_EQ(counted, c.samples.size());
    // With bounds, every face has a row, its certified bound at least its lower one.
    EXPECT_EQ(c.faces.size(), c.range.count);
    ASSERT_EQ(c.faces.upper.size(), c.faces.size());
    for (std::size_t i = 0; i < c.faces.size(); ++i) EXPECT_GE(c.faces.upper[i], c.faces.max[i]);
    sum.merge(c.accumulator);
    bounds.merge(c.certified);
  }
  EXPECT_EQ(next_face, p.a.store->size());
  EXPECT_EQ(samples, r.stats.samples);
  ASSERT_TRUE(r.vertices);
  ASSERT_TRUE(r.bounds);
  EXPECT_EQ(bounds.upper, r.bounds->upper);
  EXPECT_EQ(bounds.points, r.bounds->points);
  sum.add_maxima(*r.vertices);  // the side's figures have its vertices' maxima too
  sum.add_maxima(bounds.max);  // and the bound's points'
  SideStats figures = sum.stats();
  figures.vertices_evaluated = r.vertices->evaluated;
  figures.upper = bounds.upper;
  EXPECT_GE(*figures.upper, figures.max);
  EXPECT_EQ(figures.to_json(), r.stats.to_json());  // the same exact sums
  EXPECT_EQ(r.vertices->evaluated, p.a.stats.vertices);
  EXPECT_GE(sink.flushes, 1);
}

TEST(SideRunner, SameBitsForAnyChunkingThreadsAndSink) {
  Pair p;
  Keep many, one;
  const SideResult a = p.run(options(), 8 << 20, &many);
  const SideResult b = p.run(options(), std::uint64_t(4) << 30, &one);
  const SideResult c = p.run(options(), 8 << 20, nullptr);
  SideResult d;
  {
    tbb::global_control threads(tbb::global_control::max_allowed_parallelism, 1);
    d = p.run(options(), 8 << 20, nullptr);
  }
  EXPECT_EQ(one.chunks.size(), 1u);
  EXPECT_EQ(a.accumulator.state(), b.accumulator.state());
  EXPECT_EQ(a.accumulator.state(), c.accumulator.state());
  EXPECT_EQ(a.accumulator.state(), d.accumulator.state());
  std::vector<double> da, db;
  for (const auto& ch : many.chunks) da.insert(da.end(), ch.samples.distance.begin(), ch.samples.distance.end());
  for (const auto& ch : one.chunks) db.insert(db.end(), ch.samples.distance.begin(), ch.samples.distance.end());
  EXPECT_EQ(da, db);
}

TEST(SideRunner, ResumeSkipsCommittedChunksAndAddsTheirAccumulator) {
  Pair p;
  Keep full;
  const SideResult whole = p.run(options(), 8 << 20, &full);
  ASSERT_GT(full.chunks.size(), 2u);
  Keep rest;
  rest.resume_from = 2;
  rest.resumed.merge(full.chunks[0].accumulator);
  rest.resumed.merge(full.chunks[1].accumulator);
  const SideResult resumed = p.run(options(), 8 << 20, &rest);
  ASSERT_EQ(rest.chunks.size(), full.chunks.size() - 2);
  EXPECT_EQ(rest.chunks.front().index, 2u);
  EXPECT_EQ(rest.chunks.front().samples.distance, full.chunks[2].samples.distance);
  EXPECT_EQ(resumed.stats.to_json(), whole.stats.to_json());
}

// Cancellation: the chunk in progress is finished and handed over, the sink flushed, and
// Interrupted thrown.
TEST(SideRunner, CancelCommitsWhatIsDoneThenThrows) {
  Pair p;
  class CancelAfterFirst final : public Progress {
  public:
    std::atomic<bool>* flag;
    std::string phase;
    explicit CancelAfterFirst(std::atomic<bool>* f) : flag(f) {}
    void begin(const std::string& ph, std::uint64_t, const char*) override { phase = ph; }
    void update(std::uint64_t) override {
      if (phase.find("sampling") != std::string::npos) *flag = true;
    }
    void end() override {}
  };
  std::atomic<bool> cancel{false};
  CancelAfterFirst progress(&cancel);
  Control ctl{&progress, &cancel};
  Keep sink;
  EXPECT_THROW(p.run(options(), 8 << 20, &sink, ctl), Interrupted);
  EXPECT_EQ(sink.chunks.size(), 1u);
  EXPECT_GE(sink.flushes, 1);
}

TEST(SideRunner, BricksGiveTheSameBitsAsTheGrid) {
  Pair p(6);  // 81,920 faces: about 25 MB for a grid in memory, bricks of 4,096 faces
  Keep grid, bricks;
  const SideResult a = p.run(options(), std::uint64_t(4) << 30, &grid);
  const SideResult b = p.run(options(), 16 << 20, &bricks);  // an index share of 7.5 MB
  EXPECT_EQ(a.bricks, 1u);
  EXPECT_GT(b.bricks, 4u);
  EXPECT_EQ(a.accumulator.state(), b.accumulator.state());
  std::vector<double> da, db;
  for (const auto& ch : grid.chunks) da.insert(da.end(), ch.samples.distance.begin(), ch.samples.distance.end());
  for (const auto& ch : bricks.chunks) db.insert(db.end(), ch.samples.distance.begin(), ch.samples.distance.end());
  EXPECT_EQ(da, db);
}

// A wavy sheet over a plane, as a soup of separate triangles (each vertex stored once per
// face, so the pass must weld them): the vertices welded in a hash table (within the
// budget) and by the external sort (a budget of nothing) give the same maxima, count and
// signs, and the analytic values.
TEST(SideRunner, VerticesWeldedInMemoryOrSortedAlike) {
  Scratch s;
  PolyMesh wave = grid(12, 12);
  double top = 0, bottom = 0;
  for (auto& v : wave.vertices) {
    v.z = 0.05 * std::sin(7 * v.x + 1) * std::cos(5 * v.y);
    top = std::max(top, v.z);
    bottom = std::max(bottom, -v.z);
  }
  PolyMesh soup;
  for (const auto& f : triangulated(wave).faces) {
    std::vector<std::uint32_t> g;
    for (auto k : f) {
      g.push_back(static_cast<std::uint32_t>(soup.vertices.size()));
      soup.vertices.push_back(wave.vertices[static_cast<std::size_t>(k)]);
    }
    soup.faces.push_back(g);
  }
  IngestOptions io;
  io.build_store = true;
  const IngestResult a = ingest_mesh(s.write("soup.ply", ply_float(soup)), io, s.dir());
  const IngestResult b = ingest_mesh(s.write("plane.ply", ply_float(triangulated(grid(1, 1)))), io, s.dir());
  const auto index = make_memory_index(*b.store);
  const Box3 box = a.stats.bbox;
  const VertexMaxima hashed =
      evaluate_vertices(*a.store, box, *index, SignFrom::pivot, 0.1, std::size_t(1) << 30, s.dir(), Control(), "t")
          .maxima;
  const VertexMaxima sorted =
      evaluate_vertices_by(VertexPath::sort, *a.store, box, *index, SignFrom::pivot, 0.1, 0, s.dir(), Control(), "t")
          .maxima;
  EXPECT_EQ(hashed.evaluated, 13u * 13u);
  EXPECT_EQ(sorted.evaluated, hashed.evaluated);
  for (int k = 0; k < 3; ++k) EXPECT_EQ(hashed.max[k], sorted.max[k]) << k;
  // Float coordinates: the distances are the stored z's; a crest is negative (the
  // reference lies behind the pivot's normal there), a trough positive.
  EXPECT_EQ(hashed.max[SideAccumulator::negative], static_cast<double>(static_cast<float>(top)));
  EXPECT_EQ(hashed.max[SideAccumulator::positive], static_cast<double>(static_cast<float>(bottom)));
}

// Only the maxima are wanted, so the pass skips a vertex that one face proves below the
// maxima of both signs found so far: on a noisy sheet over a plane (81 x 81 vertices, the
// largest deviations anywhere in the order) the maxima are still the largest |z| of each
// sign, exactly.
TEST(SideRunner, VerticesSkippedOnlyBelowTheMaxima) {
  Scratch s;
  PolyMesh sheet = grid(80, 80);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-0.01, 0.01);
  double top = 0, bottom = 0;
  for (auto& v : sheet.vertices) {
    v.z = u(rng);
    top = std::max(top, static_cast<double>(static_cast<float>(v.z)));
    bottom = std::max(bottom, -static_cast<double>(static_cast<float>(v.z)));
  }
  IngestOptions io;
  io.build_store = true;
  const IngestResult a = ingest_mesh(s.write("sheet.ply", ply_float(triangulated(sheet))), io, s.dir());
  const IngestResult b = ingest_mesh(s.write("plane.ply", ply_float(triangulated(grid(1, 1)))), io, s.dir());
  const auto index = make_memory_index(*b.store);
  for (VertexPath path : {VertexPath::table, VertexPath::stream, VertexPath::sort}) {
    const VertexPassResult r = evaluate_vertices_by(path, *a.store, a.stats.bbox, *index, SignFrom::pivot, 0.1,
                                                    std::size_t(1) << 30, s.dir(), Control(), "t");
    EXPECT_EQ(r.path, path);
    const VertexMaxima& m = r.maxima;
    EXPECT_EQ(m.evaluated, 81u * 81u);
    EXPECT_EQ(m.max[SideAccumulator::negative], top) << int(path);
    EXPECT_EQ(m.max[SideAccumulator::positive], bottom) << int(path);
  }
}

}  // namespace
