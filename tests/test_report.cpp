// compare/report.cpp: SPEC.md's JSON and the paper's Figure 4 text, from a comparison of
// known figures (a cube inside one 1.1 times larger: every error 0.05 forward).

#include <gtest/gtest.h>

#include "helpers.h"
#include "metro/pipeline/run_compare.h"

using namespace metro;
using namespace metro::test;

namespace {

CompareResult cubes(bool symmetric) {
  static Scratch s;
  CompareOptions o;
  o.mesh_a = s.write("a.ply", ply_ascii(cube()));
  o.mesh_b = s.write("b.ply", ply_ascii(cube(1.1)));
  o.symmetric = symmetric;
  o.memory_limit = std::uint64_t(256) << 20;
  return run_compare(o);
}

TEST(Report, JsonHasSpecsKeysAndTimingOnlyWhenAsked) {
  const CompareResult r = cubes(true);
  const std::string j = report_json(r), bare = report_json(r, false);
  for (const char* key : {"\"version\"", "\"meshes\"", "\"forward\"", "\"backward\"", "\"hausdorff\"", "\"verify\"",
                          "\"samples_positive\"", "\"area_sampled\"", "\"max_negative\"", "\"rms_positive\"",
                          "\"volume_total\""})
    EXPECT_NE(bare.find(key), std::string::npos) << key;
  EXPECT_NE(j.find("\"timing\""), std::string::npos);
  EXPECT_EQ(bare.find("\"timing\""), std::string::npos);
  // The ingest's stages of each mesh, which took some time, and the scratch's peak.
  for (const char* key : {"\"ingest\"", "\"decode\"", "\"dereference\"", "\"faces\"", "\"edges\"", "\"components\"",
                          "\"store\"", "\"scratch_peak_bytes\""})
    EXPECT_NE(j.find(key, j.find("\"timing\"")), std::string::npos) << key;
  EXPECT_GT(r.ingest_a.total(), 0);
  EXPECT_GT(r.ingest_b.decode, 0);
  EXPECT_GE(r.read_seconds, r.ingest_a.total() + r.ingest_b.total());
  const std::size_t end = bare.rfind(']');  // the warnings' end: the rest is the same up to there
  EXPECT_EQ(j.substr(0, end), bare.substr(0, end));
  EXPECT_NEAR(r.forward.stats.max, 0.05, 1e-7);
  EXPECT_NE(bare.find("\"hausdorff\": " + std::string("0.")), std::string::npos) << bare;
}

TEST(Report, OneSidedJsonHasNullBackwardAndHausdorff) {
  const std::string j = report_json(cubes(false), false);
  EXPECT_NE(j.find("\"backward\": null"), std::string::npos) << j;
  EXPECT_NE(j.find("\"hausdorff\": null"), std::string::npos) << j;
}

TEST(Report, TextIsThePapersTableAtEachVerbosity) {
  const CompareResult r = cubes(true);
  const std::string normal = report_text(r, Verbosity::normal), quiet = report_text(r, Verbosity::quiet),
                    verbose = report_text(r, Verbosity::verbose);
  for (const char* row : {"Maximal Error", "Mean Error", "Mean Square Error (RMS)", "Volume of Difference", "E+ :",
                          "E- :", "Et :", "Hausdorff distance"})
    EXPECT_NE(normal.find(row), std::string::npos) << row;
  EXPECT_EQ(normal.find("Time (s)"), std::string::npos);
  EXPECT_NE(verbose.find("Time (s)"), std::string::npos);
  EXPECT_NE(verbose.find("Cell size"), std::string::npos);
  EXPECT_LT(quiet.size(), normal.size());
  EXPECT_NE(quiet.find("Forward: samples"), std::string::npos) << quiet;
  EXPECT_NE(quiet.find("Backward: samples"), std::string::npos) << quiet;
  // Labels that say what they count: the paper's legend for Edge Length, and the work per
  // sample (not per second).
  EXPECT_NE(normal.find("Edge Length = total length of the FEATURE edges only: dihedral angle over 30 degrees"),
            std::string::npos)
      << normal;
  EXPECT_NE(verbose.find("| Faces tested/sample"), std::string::npos) << verbose;
  EXPECT_EQ(verbose.find("Faces tested / s."), std::string::npos);
}

// Each side's step is the one given (-l), not 100 h / diagonal computed again: 0.1 reads
// 0.1 on both sides, however the diagonals round.
TEST(Report, StepIsTheOneGiven) {
  static Scratch s;
  CompareOptions o;
  PolyMesh a = cube(), b = cube(1.1);
  for (auto& v : a.vertices) v = v * 0.7071;  // diagonals where 100 (h / d) / 100 rounds off
  for (auto& v : b.vertices) v = v * 1.3333;
  o.mesh_a = s.write("sa.ply", ply_ascii(a));
  o.mesh_b = s.write("sb.ply", ply_ascii(b));
  o.symmetric = true;
  o.step = 0.1;
  const CompareResult r = run_compare(o);
  ASSERT_TRUE(r.backward);
  EXPECT_EQ(r.forward.step, 0.1);
  EXPECT_EQ(r.backward->step, 0.1);
  const std::string j = report_json(r, false);
  EXPECT_EQ(j.find("0.09999999999999999"), std::string::npos) << j;
  EXPECT_EQ(j.find("0.10000000000000001"), std::string::npos) << j;
}

}  // namespace
