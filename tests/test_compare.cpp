#include <gtest/gtest.h>

#include "helpers.h"
#include "metro/compare/side_runner.h"
#include "metro/ingest/ingest.h"
#include "metro/pipeline/run_compare.h"

using namespace metro;
using namespace metro::test;

namespace {

CompareOptions options(const std::string& a, const std::string& b) {
  CompareOptions o;
  o.mesh_a = a;
  o.mesh_b = b;
  o.memory_limit = std::uint64_t(512) << 20;
  return o;
}

// Collects every sample's signed distance through the run-file interface.
class Collect final : public ChunkSink {
public:
  std::vector<double> distance[2];
  std::uint64_t committed(Side) const override { return 0; }
  SideAccumulator committed_accumulator(Side) const override { return {}; }
  std::vector<ChunkRange> plan(Side, std::vector<ChunkRange> p) override { return p; }
  void write(ChunkSamples&& c) override {
    auto& d = distance[side_index(c.side)];
    d.insert(d.end(), c.samples.distance.begin(), c.samples.distance.end());
  }
};

std::vector<double> forward_distances(const std::string& a, const std::string& b, double step) {
  TempDir tmp("", "metro-cmp");
  IngestOptions io;
  io.build_store = true;
  IngestResult ra = ingest_mesh(a, io, tmp), rb = ingest_mesh(b, io, tmp);
  CompareOptions o = options(a, b);
  SideSpec spec;
  spec.h = step / 100 * ra.stats.bbox_diagonal;
  spec.diagonal = ra.stats.bbox_diagonal;
  Collect sink;
  run_side(*ra.store, *rb.store, spec, o, plan_memory(o.memory_limit), tmp, Control(), &sink);
  return sink.distance[0];
}

TEST(Compare, CubeAgainstItselfScaledUp) {
  Scratch s;
  std::string a = s.write("cube.ply", ply_float(cube())), b = s.write("cube11.ply", ply_float(cube(1.1)));
  auto d = forward_distances(a, b, 1.0);
  ASSERT_GT(d.size(), 10000u);
  for (double e : d) ASSERT_NEAR(e, 0.05, 1e-7);  // every sample positive, at 0.05 (float input)
  CompareResult r = run_compare(options(a, b));
  EXPECT_EQ(r.forward.stats.samples_positive, r.forward.stats.samples);
  EXPECT_NEAR(r.forward.stats.max, 0.05, 1e-7);
  EXPECT_NEAR(r.forward.stats.mean, 0.05, 1e-7);
  EXPECT_NEAR(r.forward.stats.area_sampled, 6.0, 0.05);
  EXPECT_NEAR(r.forward.stats.volume_total, 0.3, 0.003);  // 6 faces x 0.05
  EXPECT_EQ(r.forward.stats.max_negative, 0.0);
}

TEST(Compare, CubeAgainstItselfScaledDown) {
  Scratch s;
  std::string a = s.write("cube.ply", ply_float(cube())), b = s.write("cube09.ply", ply_float(cube(0.9)));
  auto d = forward_distances(a, b, 1.0);
  ASSERT_GT(d.size(), 10000u);
  for (double e : d) {
    ASSERT_LT(e, 0.0);  // every sample negative
    ASSERT_GE(-e, 0.05 - 1e-7);
    ASSERT_LE(-e, 0.05 * std::sqrt(3.0) + 1e-7);
  }
  CompareResult r = run_compare(options(a, b));
  EXPECT_EQ(r.forward.stats.samples_negative, r.forward.stats.samples);
  EXPECT_GT(r.forward.stats.max_negative, 0.0707);  // corners reach sqrt(3) 0.05, edges sqrt(2) 0.05
}

TEST(Compare, ParallelPlanes) {
  Scratch s;
  std::string a = s.write("p0.ply", ply_float(grid(10, 10, 0.0))), b = s.write("p1.ply", ply_float(grid(10, 10, 0.01)));
  auto d = forward_distances(a, b, 0.2);
  for (double e : d) ASSERT_NEAR(e, 0.01, 1e-9);
  CompareResult r = run_compare(options(a, b));
  EXPECT_NEAR(r.forward.stats.area_sampled, 1.0, 0.01);
  EXPECT_NEAR(r.forward.stats.volume_total, 0.01, 1e-4);
  EXPECT_NEAR(r.forward.stats.rms, 0.01, 1e-9);
  EXPECT_EQ(r.forward.stats.samples_positive, r.forward.stats.samples);
  // -s: the other way round the upper plane sees the lower one below its normal.
  CompareOptions o = options(a, b);
  o.symmetric = true;
  r = run_compare(o);
  ASSERT_TRUE(r.backward);
  EXPECT_EQ(r.backward->stats.samples_negative, r.backward->stats.samples);
  EXPECT_NEAR(*r.hausdorff, 0.01, 1e-9);
}

// SPEC.md's weights: the samples of a face share its area, so a mesh whose every face has
// a lattice point is sampled over exactly its area, in both modes.
TEST(Compare, AreaSampledIsTheAreaWhenEveryFaceHasASample) {
  Scratch s;
  std::string a = s.write("a.ply", ply_float(triangulated(grid(8, 8, 0.0, true)))), b = s.write("b.ply", ply_float(cube(2)));
  for (bool mc : {false, true}) {
    CompareOptions o = options(a, b);
    o.montecarlo = mc;
    o.step = 0.5;  // h = 0.007: every face of the 8 x 8 grid (area 0.0078) has samples
    CompareResult r = run_compare(o);
    EXPECT_NEAR(r.forward.stats.area_sampled, r.a.area, 1e-13 * r.a.area) << (mc ? "-r" : "scan conversion");
  }
}

// More than 1% of the pivot's area in faces smaller than h^2: a warning naming the step
// that gives every face a sample (the cube's faces have area 0.5: h = 0.707, 40.8% of the
// diagonal), kept by the run file for a resume of the finished run.
TEST(Compare, WarnsWhenFacesAreSmallerThanTheStep) {
  Scratch s;
  std::string a = s.write("a.ply", ply_ascii(cube())), b = s.write("b.ply", ply_ascii(cube(1.05)));
  CompareOptions o = options(a, b);
  o.step = 42;  // h^2 = 0.53 above the faces' 0.5, and 11 samples expected (10 at least)
  o.output = s.path("r.h5");
  CompareResult r = run_compare(o);
  ASSERT_EQ(r.warnings.size(), 1u);
  EXPECT_NE(r.warnings[0].find("forward: 100% of a.ply's area is in faces smaller than the step squared"),
            std::string::npos) << r.warnings[0];
  EXPECT_NE(r.warnings[0].find("-l 40.8 "), std::string::npos) << r.warnings[0];
  o.resume = true;
  EXPECT_EQ(run_compare(o).warnings, r.warnings);
  // Killed once the forward side is done, then resumed: the forward side comes from the
  // run file, with its warning.
  const std::string cmd = a + " " + b + " -s -l42 -q --json " + s.path("k.json") + " -o " + s.path("k.h5");
  EXPECT_NE(run_metro(cmd, "METRO_TEST_SIGNAL='KILL 1 backward: sampling'").code, 0);
  ASSERT_EQ(run_metro(cmd + " --resume").code, 0);
  EXPECT_NE(read_file(s.path("k.json")).find("forward: 100% of a.ply"), std::string::npos) << read_file(s.path("k.json"));
  o.output.clear();
  o.resume = false;
  o.step = 10;
  EXPECT_TRUE(run_compare(o).warnings.empty());
}

// The pivot's worst point is a vertex (a spike's apex, 0.25 above the reference plane),
// which no lattice point reaches: the maximum is the apex's distance exactly, signed by
// the pivot's pseudo-normal there (up: the plane is inside), or by the reference's.
TEST(Compare, EveryVertexEntersTheMaxima) {
  Scratch s;
  PolyMesh spike = grid(4, 4);
  spike.vertices[12].z = 0.25;  // the centre of the 5 x 5 vertices
  std::string a = s.write("spike.ply", ply_float(triangulated(spike)));
  std::string b = s.write("plane.ply", ply_float(triangulated(grid(1, 1))));
  CompareOptions o = options(a, b);
  CompareResult r = run_compare(o);
  EXPECT_EQ(r.forward.stats.max, 0.25);
  EXPECT_EQ(r.forward.stats.max_negative, 0.25);
  EXPECT_EQ(r.forward.stats.vertices_evaluated, 25u);
  EXPECT_NE(report_json(r, false).find("\"vertices_evaluated\":25"), std::string::npos);
  o.sign_from = SignFrom::reference;
  r = run_compare(o);
  EXPECT_EQ(r.forward.stats.max_positive, 0.25);
  // The samples alone stay below: the means do not see the vertices.
  EXPECT_LT(r.forward.stats.mean, 0.25);
  // With a run file, resumed when done: the same figures.
  o.output = s.path("spike.h5");
  const std::string first = report_json(run_compare(o), false);
  o.resume = true;
  EXPECT_EQ(report_json(run_compare(o), false), first);
}

// A reflex edge: two faces at right angles, normals +x and +y, meeting along x = y = 1.
PolyMesh reflex_corner() {
  PolyMesh m;
  m.vertices = {{1, 1, 0}, {1, 2, 0}, {1, 2, 1}, {1, 1, 1}, {2, 1, 1}, {2, 1, 0}};
  m.faces = {{0, 1, 2}, {0, 2, 3}, {0, 3, 4}, {0, 4, 5}};
  return m;
}

PolyMesh tiny_triangle(Vec3 p) {
  PolyMesh m;
  const double e = 1e-3;
  m.vertices = {p + Vec3{-e, -e, 0}, p + Vec3{e, -e, 0}, p + Vec3{0, e, 0}};
  m.faces = {{0, 1, 2}};
  return m;
}

struct SignCase {
  Vec3 at;
  bool positive_by_reference;
};

TEST(Compare, SignFromReferenceIsRightOnEdgesAndVertices) {
  Scratch s;
  std::string ref = s.write("ref.ply", ply_ascii(reflex_corner()));
  const SignCase cases[] = {
      {{0.95, 0.95, 0.5}, false},   // inside, nearest feature the reflex edge
      {{1.05, 1.05, 0.5}, true},    // in the notch, the same edge
      {{0.95, 0.95, -0.05}, false}, // nearest feature the vertex (1, 1, 0)
      {{1.05, 1.05, -0.05}, true},
      {{0.9, 1.5, 0.5}, false},     // a face: behind x = 1
      {{1.1, 1.5, 0.5}, true},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.at.x);
    std::string piv = s.write("piv.ply", ply_ascii(tiny_triangle(c.at)));
    CompareOptions o = options(piv, ref);
    o.step = 5;
    o.sign_from = SignFrom::reference;
    CompareResult r = run_compare(o);
    ASSERT_GT(r.forward.stats.samples, 20u);
    if (c.positive_by_reference) EXPECT_EQ(r.forward.stats.samples_positive, r.forward.stats.samples);
    else EXPECT_EQ(r.forward.stats.samples_negative, r.forward.stats.samples);
  }
  // The default sign comes from the pivot's normal (+z here): the edge is level with the
  // samples, N_p . (p' - p) = 0, which counts as positive (SPEC.md).
  std::string piv = s.write("piv.ply", ply_ascii(tiny_triangle({0.95, 0.95, 0.5})));
  CompareOptions o = options(piv, ref);
  o.step = 5;
  EXPECT_EQ(run_compare(o).forward.stats.samples_positive, run_compare(o).forward.stats.samples);
}

TEST(Compare, SameReportForAnyThreadCount) {
  if (!have_datasets()) GTEST_SKIP();
  const std::string a = datasets() + "/stanford_bunny/reconstruction/bun_zipper.ply";
  const std::string b = datasets() + "/stanford_bunny/reconstruction/bun_zipper_res3.ply";
  for (bool mc : {false, true}) {
    CompareOptions o = options(a, b);
    o.symmetric = true;
    o.montecarlo = mc;
    o.threads = 1;
    std::string one = without_timing(report_json(run_compare(o)));
    o.threads = 2;
    std::string two = without_timing(report_json(run_compare(o)));
    EXPECT_EQ(one, two) << (mc ? "montecarlo" : "scan conversion");
    EXPECT_NE(one.find("\"hausdorff\": 0.00"), std::string::npos);
  }
}

TEST(Compare, VerifyAgreesWithEmbreeOnTheDragon) {
  if (!have_datasets()) GTEST_SKIP();
  CompareOptions o = options(datasets() + "/stanford_dragon/dragon_vrip.ply", datasets() + "/stanford_dragon/dragon_vrip_res3.ply");
  o.symmetric = true;
  o.verify = 200000;
  o.memory_limit = std::uint64_t(2) << 30;
  CompareResult r = run_compare(o);
  ASSERT_TRUE(r.verify());
  EXPECT_EQ(r.verify()->samples, 400000u);
  EXPECT_LE(r.verify()->max_abs_diff, 1e-7 * r.a.bbox_diagonal);
}

// Samples are settled in groups; each group answer must be exactly (distance and face)
// what a query of its own gives, on real meshes full of near-ties and duplicate faces.
TEST(Compare, GroupAnswersEqualSingleQueries) {
  if (!have_datasets()) GTEST_SKIP();
  const std::pair<const char*, const char*> pairs[] = {
      {"stanford_bunny/reconstruction/bun_zipper.ply", "stanford_bunny/reconstruction/bun_zipper_res3.ply"},
      {"stanford_dragon/dragon_vrip_res2.ply", "stanford_dragon/dragon_vrip_res4.ply"},
      {"other_scans/nefertiti_100k.ply", "other_scans/nefertiti_remesh_70k.ply"}};
  for (const auto& [a, b] : pairs) {
    for (SignFrom sign : {SignFrom::pivot, SignFrom::reference}) {
      CompareOptions o = options(datasets() + "/" + a, datasets() + "/" + b);
      o.symmetric = true;
      o.check_groups = true;
      o.sign_from = sign;
      o.memory_limit = std::uint64_t(32) << 20;  // many chunks, bricks for the larger meshes
      EXPECT_NO_THROW(run_compare(o)) << a;
    }
    // In memory the samples are settled in bins with the grid's cells (settle_bin), and by
    // scan conversion and by -r.
    for (bool montecarlo : {false, true}) {
      CompareOptions o = options(datasets() + "/" + a, datasets() + "/" + b);
      o.symmetric = true;
      o.check_groups = true;
      o.montecarlo = montecarlo;
      o.samples = 300000;
      o.memory_limit = std::uint64_t(2) << 30;
      EXPECT_NO_THROW(run_compare(o)) << a << (montecarlo ? " -r" : "");
    }
  }
}

TEST(Compare, InputErrors) {
  Scratch s;
  std::string pts = s.write("pts.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n");
  std::string c = s.write("c.ply", ply_ascii(cube()));
  EXPECT_THROW(run_compare(options(pts, c)), InputError);  // a pivot without faces
  CompareOptions o = options(c, pts);
  CompareResult r;
  EXPECT_THROW(r = run_compare(o), InputError);  // nothing to measure against
}

// A unit sheet with one referenced vertex a million units away: the default step (0.1% of
// the diagonal) is then larger than the mesh, which is refused with a suggestion rather
// than reported as "samples 0, max 0"; with -n the sliver to the far vertex holds one
// lattice point where the area promises 10,000, which warns and names -r.
TEST(Compare, AStepLargerThanTheMeshIsNeverAResult) {
  Scratch s;
  PolyMesh m = triangulated(grid(4, 4));
  m.vertices.push_back({1e6, 0, 0});
  m.faces.push_back({4, static_cast<std::uint32_t>(m.vertices.size() - 1), 9});
  const std::string a = s.write("outlier.ply", ply_float(m));
  try {
    run_compare(options(a, a));
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("is larger than the mesh"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("-n SAMPLES"), std::string::npos) << e.what();
  }
  CompareOptions o = options(a, a);
  o.samples = 10000;
  const CompareResult r = run_compare(o);
  EXPECT_LT(r.forward.stats.samples, 1000u);
  bool warned = false;
  for (const auto& w : r.warnings) warned |= w.find("-r (Monte Carlo)") != std::string::npos;
  EXPECT_TRUE(warned);
  o.montecarlo = true;
  const CompareResult mc = run_compare(o);
  EXPECT_EQ(mc.forward.stats.samples, 10000u);
  for (const auto& w : mc.warnings) EXPECT_EQ(w.find("-r (Monte Carlo)"), std::string::npos) << w;
}

TEST(Compare, WarnsWhenTheDiagonalsDiffer) {
  Scratch s;
  std::string a = s.write("a.ply", ply_ascii(cube())), b = s.write("b.ply", ply_ascii(cube(1.5)));
  CompareResult r = run_compare(options(a, b));
  ASSERT_EQ(r.warnings.size(), 1u);
  EXPECT_NE(report_json(r).find("differ by more than 10%"), std::string::npos);
  EXPECT_TRUE(run_compare(options(a, s.write("c.ply", ply_ascii(cube(1.05))))).warnings.empty());
}

}  // namespace
