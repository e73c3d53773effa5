// Partial overlap (docs/cli.md): --max-distance and --ignore-boundary count samples apart
// and leave them out of every figure; the run file keeps them, flagged, and queries take
// them back on request. Checked on a plane half covered by a parallel plane, whose answers
// are known, and the boundary test of both indexes against the geometry's own border.

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <regex>

#include "helpers.h"
#include "metro/index/nearest_index.h"
#include "metro/ingest/ingest.h"

using namespace metro;
using namespace metro::test;

namespace {

// The number after `"key":` in the object `"side":{...}` of a JSON text (NAN if none;
// -1 for null).
double value_of(const std::string& json, const std::string& side, const std::string& key) {
  const std::size_t at = side.empty() ? 0 : json.find("\"" + side + "\":");
  const std::size_t k = json.find("\"" + key + "\":", at == std::string::npos ? 0 : at);
  if (at == std::string::npos || k == std::string::npos) return NAN;
  std::size_t v = k + key.size() + 3;
  while (v < json.size() && json[v] == ' ') ++v;
  if (json.compare(v, 4, "null") == 0) return -1;
  return std::strtod(json.c_str() + v, nullptr);
}

// A over [0,2] x [0,1] at z = 0; B over [0,1]^2 at z = 0.125 (float-exact): a sample of A
// at x < 1 is 0.125 from B's inside, one at x > 1 sqrt((x-1)^2 + 0.125^2) from B's border.
struct Planes {
  Scratch s;
  std::string a, b;
  Planes() {
    PolyMesh pa = grid(40, 20), pb = grid(20, 20, 0.125);
    for (Vec3& v : pa.vertices) v.x *= 2;
    a = s.write("a.ply", ply_float(triangulated(pa)));
    b = s.write("b.ply", ply_float(triangulated(pb)));
  }
  RunResult run(const std::string& options) const { return run_metro(a + " " + b + " -t " + options + " --json -"); }
};

constexpr double kZ = 0.125;

TEST(PartialOverlap, SamplesBeyondTheDistanceAreCountedApart) {
  const Planes p;
  const RunResult all = p.run(""), cut = p.run("--max-distance 0.25");
  ASSERT_EQ(all.code, 0) << all.err;
  ASSERT_EQ(cut.code, 0) << cut.err;
  // Without the option: null counts; with it, the figures of the samples within 0.25.
  EXPECT_EQ(value_of(all.out, "forward", "samples_beyond"), -1);
  EXPECT_EQ(value_of(all.out, "forward", "samples_on_boundary"), -1);
  EXPECT_GT(value_of(all.out, "forward", "max"), 0.9);
  EXPECT_LE(value_of(cut.out, "forward", "max"), 0.25);
  EXPECT_GT(value_of(cut.out, "forward", "max"), 0.24);
  EXPECT_EQ(value_of(cut.out, "forward", "max_distance"), 0.25);
  EXPECT_EQ(value_of(cut.out, "forward", "samples_on_boundary"), -1);
  EXPECT_EQ(value_of(cut.out, "forward", "upper"), -1);  // no certified bound with a filter
  // Nothing lost: the samples and the area are those of the run without it.
  const double n = value_of(cut.out, "forward", "samples"), beyond = value_of(cut.out, "forward", "samples_beyond");
  EXPECT_EQ(n + beyond, value_of(all.out, "forward", "samples"));
  const double area = value_of(cut.out, "forward", "area_sampled") + value_of(cut.out, "forward", "area_beyond");
  EXPECT_NEAR(area, value_of(all.out, "forward", "area_sampled"), 1e-12);
  // Beyond 0.25: x > 1 + sqrt(0.25^2 - 0.125^2), a strip of width 1 - 0.2165.
  EXPECT_NEAR(value_of(cut.out, "forward", "area_beyond"), 1 - std::sqrt(0.25 * 0.25 - kZ * kZ), 0.01);
  // A percentage of the pivot's diagonal (sqrt 5).
  const RunResult pct = p.run("--max-distance 10%");
  ASSERT_EQ(pct.code, 0) << pct.err;
  EXPECT_DOUBLE_EQ(value_of(pct.out, "forward", "max_distance"), 0.1 * std::sqrt(5.0));
  EXPECT_LE(value_of(pct.out, "forward", "max"), 0.1 * std::sqrt(5.0));
  // The text report says it.
  const RunResult text = run_metro(p.a + " " + p.b + " -t --max-distance 0.25");
  EXPECT_TRUE(std::regex_search(text.out, std::regex("\\| Beyond max dist\\. +[0-9]+ \\(area 0\\.78"))) << text.out;
}

TEST(PartialOverlap, SamplesWhoseNearestPointIsOnTheOtherBorderAreCountedApart) {
  const Planes p;
  const RunResult all = p.run(""), r = p.run("--ignore-boundary");
  ASSERT_EQ(r.code, 0) << r.err;
  // Left: the samples over B's inside, each exactly 0.125 away (A's pseudo-normal sign).
  EXPECT_EQ(value_of(r.out, "forward", "max"), kZ);
  EXPECT_EQ(value_of(r.out, "forward", "mean"), kZ);
  EXPECT_EQ(value_of(r.out, "forward", "rms"), kZ);
  EXPECT_EQ(value_of(r.out, "forward", "samples_beyond"), -1);
  EXPECT_NEAR(value_of(r.out, "forward", "area_sampled"), 1.0, 0.01);
  EXPECT_NEAR(value_of(r.out, "forward", "area_on_boundary"), 1.0, 0.01);
  EXPECT_EQ(value_of(r.out, "forward", "samples") + value_of(r.out, "forward", "samples_on_boundary"),
            value_of(all.out, "forward", "samples"));
  // The percentiles, from the samples kept, are all 0.125 too; and the pivot's vertices
  // over B's border (x = 1, and beyond) are no maximum.
  EXPECT_EQ(value_of(r.out, "percentiles", "50"), kZ);
  EXPECT_EQ(value_of(r.out, "percentiles", "99.9"), kZ);
  // Both: a sample beyond is counted beyond, wherever its nearest point.
  const RunResult both = p.run("--ignore-boundary --max-distance 0.25");
  ASSERT_EQ(both.code, 0) << both.err;
  EXPECT_EQ(value_of(both.out, "forward", "samples"), value_of(r.out, "forward", "samples"));
  EXPECT_EQ(value_of(both.out, "forward", "samples_beyond") + value_of(both.out, "forward", "samples_on_boundary"),
            value_of(r.out, "forward", "samples_on_boundary"));
  // -s: B's side has its samples all over A's inside.
  const RunResult sym = p.run("-s --ignore-boundary");
  ASSERT_EQ(sym.code, 0) << sym.err;
  EXPECT_EQ(value_of(sym.out, "backward", "max"), kZ);
  EXPECT_EQ(value_of(sym.out, "backward", "samples_on_boundary"), 0);
}

TEST(PartialOverlap, TheRunFileKeepsEverySampleFlaggedAndQueriesTakeThemBack) {
  const Planes p;
  const std::string run = p.s.path("r.h5"), plain = p.s.path("plain.h5");
  const RunResult r = run_metro(p.a + " " + p.b + " -t --ignore-boundary --max-distance 0.25 -o " + run + " --json -");
  ASSERT_EQ(r.code, 0) << r.err;
  ASSERT_EQ(run_metro(p.a + " " + p.b + " -t -o " + plain).code, 0);
  const std::string box = " region --box -1 -1 -1 3 3 3 --json -";
  // By default a query answers over the figures' samples, the same ones as the report.
  const RunResult in = run_metro("query " + run + box);
  ASSERT_EQ(in.code, 0) << in.err;
  EXPECT_EQ(value_of(in.out, "", "samples"), value_of(r.out, "forward", "samples")) << in.out;
  EXPECT_EQ(value_of(in.out, "", "mean"), value_of(r.out, "forward", "mean"));
  // Taken back, each class, then both: the run without the options.
  const RunResult whole = run_metro("query " + plain + box);
  const RunResult back = run_metro("query " + run + box + " --include beyond,boundary");
  ASSERT_EQ(back.code, 0) << back.err;
  EXPECT_EQ(value_of(back.out, "", "samples"), value_of(whole.out, "", "samples"));
  EXPECT_EQ(value_of(back.out, "", "area_sampled"), value_of(whole.out, "", "area_sampled"));
  EXPECT_EQ(value_of(back.out, "", "max"), value_of(whole.out, "", "max"));
  const RunResult beyond = run_metro("query " + run + box + " --include beyond");
  EXPECT_EQ(value_of(beyond.out, "", "samples"),
            value_of(r.out, "forward", "samples") + value_of(r.out, "forward", "samples_beyond"));
  const RunResult border = run_metro("query " + run + box + " --include boundary");
  EXPECT_EQ(value_of(border.out, "", "samples"),
            value_of(r.out, "forward", "samples") + value_of(r.out, "forward", "samples_on_boundary"));
  // The histogram and above likewise.
  const RunResult h = run_metro("query " + run + " histogram --bins 8 --json -");
  EXPECT_EQ(value_of(h.out, "", "samples"), value_of(r.out, "forward", "samples")) << h.out;
  const RunResult above = run_metro("query " + run + " above 0.2 --include beyond --json -");
  EXPECT_EQ(value_of(above.out, "", "samples"), value_of(r.out, "forward", "samples_beyond")) << above.out;
  // The summary gives the report's counts back.
  const RunResult sum = run_metro("query " + run + " summary --json -");
  EXPECT_EQ(value_of(sum.out, "forward", "samples_beyond"), value_of(r.out, "forward", "samples_beyond")) << sum.out;
  EXPECT_EQ(value_of(sum.out, "forward", "area_on_boundary"), value_of(r.out, "forward", "area_on_boundary"));
  // A resume checks the options.
  const RunResult other = run_metro(p.a + " " + p.b + " -t --ignore-boundary -o " + run + " --resume");
  EXPECT_EQ(other.code, 4) << other.err;
  EXPECT_NE(other.err.find("--max-distance"), std::string::npos) << other.err;
}

TEST(PartialOverlap, UsageErrors) {
  const Planes p;
  for (const std::string& bad : {std::string("--max-distance abc"), std::string("--max-distance -1"),
                                 std::string("--max-distance 101%"), std::string("--max-distance 1 --bound-tolerance 0.1")}) {
    const RunResult r = run_metro(p.a + " " + p.b + " " + bad);
    EXPECT_EQ(r.code, 1) << bad;
    EXPECT_TRUE(std::regex_match(r.err, std::regex("metro: error: [^\n]+\n"))) << bad << ": " << r.err;
  }
  for (const std::string& bad : {std::string("x.h5 histogram --include everything"), std::string("x.h5 summary --include beyond")}) {
    const RunResult r = run_metro("query " + bad);
    EXPECT_EQ(r.code, 1) << bad;
    EXPECT_TRUE(std::regex_match(r.err, std::regex("metro: error: [^\n]+\n"))) << bad << ": " << r.err;
  }
}

// Every sample apart leaves no figure to give: exit 2, one line with the counts (not a
// report of zeros).
TEST(PartialOverlap, NoSampleLeftIsAnErrorNotAReportOfZeros) {
  const Planes p;
  const RunResult r = run_metro(p.a + " " + p.b + " --max-distance 0.1");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_TRUE(std::regex_match(r.err, std::regex("metro: error: [^\n]+: every sample was counted apart \\([0-9]+ beyond "
                                                 "--max-distance, 0 nearest to the other's border\\)[^\n]+\n")))
      << r.err;
}

// The boundary test of the grid and of the bricks, against the border of the bumps'
// square (float-exact 0 and 1): a hit lies on a boundary edge exactly when it is on an
// edge or a vertex and its point on x or y = 0 or 1.
TEST(PartialOverlap, BothIndexesFindTheBorderOfTheSquare) {
  Scratch s;
  const std::string path = s.write("bumps.ply", ply_float(triangulated(grid(120, 120, 0, true))));
  IngestOptions io;
  io.build_store = true;
  const IngestResult mesh = ingest_mesh(path, io, s.dir());
  const auto memory = make_memory_index(*mesh.store, 2.0);
  const auto bricks = make_brick_index(*mesh.store, 2.0, 48 << 10, s.dir(), Control());
  ASSERT_GE(bricks->parts(), 16u);
  auto ms = memory->make_scratch(), bs = bricks->make_scratch();
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-0.3, 1.3), z(-0.2, 0.2);
  // Half of the points exactly over the grid's lines, so that edges and vertices are hit
  // from inside too; taken brick by brick (as the side loop does), not to reload the
  // small cache at every point.
  std::vector<Vec3> points(2000);
  for (std::size_t i = 0; i < points.size(); ++i) {
    points[i] = {u(rng), u(rng), z(rng)};
    if (i % 2) points[i].x = std::round(points[i].x * 120) / 120;
  }
  std::stable_sort(points.begin(), points.end(),
                   [&](const Vec3& a, const Vec3& b) { return bricks->locality(a) < bricks->locality(b); });
  NearestIndex::Hint mh, bh;
  std::uint64_t tested = 0, on = 0, at_vertex = 0;
  for (const Vec3& q : points) {
    const NearestHit a = memory->nearest(q, mh, *ms, tested), b = bricks->nearest(q, bh, *bs, tested);
    const Vec3& x = a.point;
    const bool border = a.feature != Feature::face && (x.x == 0 || x.x == 1 || x.y == 0 || x.y == 1);
    ASSERT_EQ(memory->on_boundary(a, *ms), border) << q.x << " " << q.y << " " << q.z;
    ASSERT_EQ(bricks->on_boundary(b, *bs), border) << q.x << " " << q.y << " " << q.z;
    on += border;
    at_vertex += border && a.feature <= Feature::vertex2 && a.feature != Feature::face;
  }
  EXPECT_GT(on, 500u);
  EXPECT_GT(at_vertex, 10u);  // the square's corners, and grid vertices on its border
}

}  // namespace
