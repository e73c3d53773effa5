// answers/colorize.cpp: the colour ramps and the per-vertex coloured PLY.

#include <gtest/gtest.h>

#include "helpers.h"
#include "metro/answers/colorize.h"

using namespace metro;
using namespace metro::test;

namespace {

using RGB = std::array<std::uint8_t, 3>;

TEST(Colorize, UnsignedRampRunsBlueToRedAndClamps) {
  EXPECT_EQ(error_color(0, 1), (RGB{0, 0, 255}));
  EXPECT_EQ(error_color(1, 1), (RGB{255, 0, 0}));
  EXPECT_EQ(error_color(5, 1), error_color(1, 1));    // above the top: the top's colour
  EXPECT_EQ(error_color(-1, 1), error_color(0, 1));   // below 0: 0's
  EXPECT_EQ(error_color(0.5, 1), (RGB{0, 255, 0}));   // the middle is green
  // From blue to red, red never falls and blue never rises.
  RGB last = error_color(0, 1);
  for (int i = 1; i <= 100; ++i) {
    const RGB c = error_color(i / 100.0, 1);
    EXPECT_GE(c[0], last[0]);
    EXPECT_LE(c[2], last[2]);
    last = c;
  }
  EXPECT_EQ(error_color(0.3, 0), error_color(0, 1));  // a zero top: everything is at 0
}

TEST(Colorize, SignedRampIsRedGreenBlue) {
  EXPECT_EQ(signed_error_color(-1, 1), (RGB{255, 0, 0}));
  EXPECT_EQ(signed_error_color(0, 1), (RGB{0, 255, 0}));
  EXPECT_EQ(signed_error_color(1, 1), (RGB{0, 0, 255}));
  EXPECT_EQ(signed_error_color(-7, 1), signed_error_color(-1, 1));
  EXPECT_EQ(signed_error_color(7, 1), signed_error_color(1, 1));
}

// A cube inside a cube 1.1 times larger: every sample is 0.05 from the outer cube, so
// every face's mean error and every vertex's quality is 0.05, at the top of the scale.
TEST(Colorize, VertexColoursAreTheIncidentFacesMeanError) {
  Scratch s;
  const std::string a = s.write("a.ply", ply_ascii(cube())), b = s.write("b.ply", ply_ascii(cube(1.1)));
  for (const char* top : {"", " -e 0.1"}) {
    SCOPED_TRACE(top);
    RunResult r = run_metro(a + " " + b + " -q --color " + s.path("c.ply") + top);
    ASSERT_EQ(r.code, 0) << r.err;
    const PlyColumns ply = read_ply_columns(s.path("c.ply"));
    ASSERT_EQ(ply.vertices, 8u);
    EXPECT_EQ(ply.faces, 12u);
    ASSERT_EQ(ply.vertex.count("quality"), 1u);
    const double scale_top = *top ? 0.1 : 0.05;
    for (std::size_t v = 0; v < 8; ++v) {
      const double q = ply.vertex.at("quality")[v];
      EXPECT_NEAR(q, 0.05, 1e-6);
      const RGB want = error_color(q, scale_top);
      for (int k = 0; k < 3; ++k) EXPECT_NEAR(ply.vertex.at(k == 0 ? "red" : k == 1 ? "green" : "blue")[v], want[k], 1.0);
      EXPECT_NEAR(ply.vertex.at("x")[v], cube().vertices[v].x, 1e-7);  // the pivot's own vertices
    }
  }
}

// A vertex of no sampled face is grey with quality 0: a pivot with an isolated triangle
// far too small for any sample.
TEST(Colorize, UnsampledVerticesAreGrey) {
  Scratch s;
  PolyMesh m = cube();
  const std::uint32_t base = static_cast<std::uint32_t>(m.vertices.size());
  m.vertices.push_back({3, 3, 3});
  m.vertices.push_back({3 + 1e-7, 3, 3});
  m.vertices.push_back({3, 3 + 1e-7, 3});
  m.faces.push_back({base, base + 1, base + 2});
  const std::string a = s.write("a.ply", ply_ascii(m)), b = s.write("b.ply", ply_ascii(cube(1.1)));
  RunResult r = run_metro(a + " " + b + " -q --color " + s.path("c.ply"));
  ASSERT_EQ(r.code, 0) << r.err;
  const PlyColumns ply = read_ply_columns(s.path("c.ply"));
  ASSERT_EQ(ply.vertices, 11u);
  for (std::size_t v = 8; v < 11; ++v) {
    EXPECT_EQ(ply.vertex.at("quality")[v], 0.0);
    EXPECT_EQ(ply.vertex.at("red")[v], ply.vertex.at("green")[v]);
    EXPECT_EQ(ply.vertex.at("green")[v], ply.vertex.at("blue")[v]);
  }
}

// The run file keeps the inputs' absolute paths: a run made with relative paths is
// coloured from another directory, and resumed from there too.
TEST(Colorize, RunFoundFromAnotherDirectory) {
  Scratch s;
  s.write("a.ply", ply_ascii(grid(6, 6)));
  s.write("b.ply", ply_ascii(grid(5, 5, 0.05, true)));
  const std::string dir = s.dir().path();
  ASSERT_EQ(run_metro("a.ply b.ply -q -o run.h5", "cd " + dir + " &&").code, 0);
  const RunResult c = run_metro("query " + dir + "/run.h5 colorize --out " + dir + "/c.ply", "cd / &&");
  EXPECT_EQ(c.code, 0) << c.err;
  EXPECT_TRUE(file_exists(dir + "/c.ply"));
  // The same run named from elsewhere is the same run: its resume finds it complete.
  const RunResult r = run_metro(dir + "/a.ply " + dir + "/b.ply -q -o " + dir + "/run.h5 --resume", "cd / &&");
  EXPECT_EQ(r.code, 0) << r.err;
}

}  // namespace

#include "answers/html_mesh.h"
#include "metro/run/run_file.h"

namespace {

// The HTML report's mesh (answers/html_mesh.cpp): whole, each vertex with the mean of its
// faces' errors; simplified within a face budget, with the vertices' clusters in memory
// or (budget 0) in a mapped file: the same mesh either way.
TEST(HtmlMesh, WholeOrSimplifiedTheSameFromMemoryOrAMappedFile) {
  Scratch s;
  const std::string a = s.write("a.ply", ply_ascii(triangulated(grid(40, 40, 0, true))));
  const std::string b = s.write("b.ply", ply_ascii(grid(8, 8, 0.02)));
  ASSERT_EQ(run_metro(a + " " + b + " -q -o " + s.path("r.h5")).code, 0);
  const auto run = RunFile::open_read(s.path("r.h5"));
  const RunSummary sum = run->summary();
  const detail::HtmlMesh whole = detail::html_mesh(*run, sum, Side::forward, a, 1000000, 1 << 30, "", Control());
  EXPECT_FALSE(whole.simplified);
  EXPECT_EQ(whole.index.size(), 3 * sum.a.faces);
  EXPECT_EQ(whole.positions.size(), 3 * sum.a.vertices);
  std::size_t valued = 0;
  for (std::size_t v = 0; v < whole.error.size(); ++v) {
    if (std::isnan(whole.error[v])) continue;
    ++valued;
    EXPECT_GE(whole.error[v], 0) << v;
    EXPECT_LE(whole.error[v], sum.accumulator[0].stats().max * (1 + 1e-6)) << v;
    EXPECT_LE(std::fabs(whole.signed_error[v]), whole.error[v] * (1 + 1e-6) + 1e-12) << v;
  }
  EXPECT_GT(valued, whole.error.size() / 2);
  const detail::HtmlMesh mem = detail::html_mesh(*run, sum, Side::forward, a, 400, 1 << 30, "", Control());
  const detail::HtmlMesh file = detail::html_mesh(*run, sum, Side::forward, a, 400, 0, "", Control());
  EXPECT_TRUE(mem.simplified);
  EXPECT_GT(mem.index.size(), 0u);
  EXPECT_LE(mem.index.size(), 3u * 400);
  EXPECT_EQ(mem.positions, file.positions);
  EXPECT_EQ(mem.index, file.index);
  ASSERT_EQ(mem.error.size(), file.error.size());
  for (std::size_t c = 0; c < mem.error.size(); ++c) {
    EXPECT_TRUE(mem.error[c] == file.error[c] || (std::isnan(mem.error[c]) && std::isnan(file.error[c]))) << c;
    // A cluster's colour is its worst face's: at most the side's maximum.
    if (!std::isnan(mem.error[c])) {
      EXPECT_LE(mem.error[c], sum.accumulator[0].stats().max * (1 + 1e-6));
    }
  }
}

}  // namespace
