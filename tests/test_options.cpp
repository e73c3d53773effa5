#include <gtest/gtest.h>

#include "cli.h"
#include "metro/core/error.h"

using namespace metro;
using metro::cli::parse_compare;

namespace {

CompareOptions parse(std::vector<std::string> a) { return parse_compare(a); }

TEST(Options, MetroShortFormsWithGluedValues) {
  CompareOptions o = parse({"a.ply", "b.ply", "-l0.5", "-a45", "-e0.01", "-s", "-q"});
  EXPECT_EQ(o.mesh_a, "a.ply");
  EXPECT_EQ(o.mesh_b, "b.ply");
  EXPECT_DOUBLE_EQ(o.step, 0.5);
  EXPECT_DOUBLE_EQ(o.crease_angle, 45);
  ASSERT_TRUE(o.max_error);
  EXPECT_DOUBLE_EQ(*o.max_error, 0.01);
  EXPECT_TRUE(o.symmetric);
  EXPECT_EQ(o.verbosity, Verbosity::quiet);
  // The paper's example: options before and after the files, a separated value.
  o = parse({"-v", "meshcomp.iv", "mesh.iv", "-l", "0.5", "-a45"});
  EXPECT_EQ(o.mesh_a, "meshcomp.iv");
  EXPECT_EQ(o.verbosity, Verbosity::verbose);
  EXPECT_DOUBLE_EQ(o.step, 0.5);
  o = parse({"a", "b", "-n8714140", "-r"});
  EXPECT_EQ(*o.samples, 8714140u);
  EXPECT_TRUE(o.montecarlo);
  EXPECT_EQ(*parse({"a", "b", "-n", "8.7e6"}).samples, 8700000u);
}

TEST(Options, DashBsIsTheSignedTextureNotBAndS) {
  CompareOptions o = parse({"a", "b", "-bs"});
  EXPECT_EQ(o.color_mode, ColorMode::signed_texture);
  EXPECT_FALSE(o.symmetric);
  o = parse({"a", "b", "-b", "-s"});
  EXPECT_EQ(o.color_mode, ColorMode::texture);
  EXPECT_TRUE(o.symmetric);
  // Short flags are not grouped.
  EXPECT_THROW(parse({"a", "b", "-sq"}), UsageError);
}

TEST(Options, LongForms) {
  CompareOptions o = parse({"--step", "0.2", "--symmetric", "--crease-angle=60", "--max-error", "1e-3", "--output", "r.h5",
                            "--resume", "--memory-limit", "512M", "--threads", "2", "--seed", "42", "--verify", "1000",
                            "--json", "-", "--color", "c.ply", "--sign-from", "reference", "--tmp-dir", "/tmp", "x", "y"});
  EXPECT_DOUBLE_EQ(o.step, 0.2);
  EXPECT_TRUE(o.symmetric);
  EXPECT_DOUBLE_EQ(o.crease_angle, 60);
  EXPECT_EQ(o.output, "r.h5");
  EXPECT_TRUE(o.resume);
  EXPECT_EQ(o.memory_limit, 512u << 20);
  EXPECT_EQ(o.threads, 2u);
  EXPECT_EQ(o.seed, 42u);
  EXPECT_EQ(o.verify, 1000u);
  EXPECT_EQ(o.json, "-");
  EXPECT_EQ(o.color, "c.ply");
  EXPECT_EQ(o.sign_from, SignFrom::reference);
  EXPECT_EQ(o.mesh_a, "x");
  EXPECT_EQ(parse({"a", "b", "--memory-limit", "1.5G"}).memory_limit, std::uint64_t(1536) << 20);
  EXPECT_EQ(parse({"a", "b", "--memory-limit", "64MiB"}).memory_limit, std::uint64_t(64) << 20);
  EXPECT_EQ(parse({"a", "b", "--texture", "--color", "t.obj"}).color_mode, ColorMode::texture);
  EXPECT_EQ(parse({"a", "b", "--signed-texture"}).color_mode, ColorMode::signed_texture);
}

TEST(Options, BadOptionsAndValuesAreUsageErrors) {
  const std::vector<std::vector<std::string>> bad = {
      {"a"},                                     // one mesh
      {"a", "b", "c"},                           // three
      {"a", "b", "-x"},                          // unknown
      {"a", "b", "--frobnicate"},                // unknown long
      {"a", "b", "--sym"},                       // no abbreviations
      {"a", "b", "-labc"},                       // not a number
      {"a", "b", "-l0"},                         // step must be > 0
      {"a", "b", "-l-1"},
      {"a", "b", "-l200"},
      {"a", "b", "-a181"},                       // angle in [0, 180]
      {"a", "b", "-e0"},                         // max error > 0
      {"a", "b", "-n0"},
      {"a", "b", "-n1.5"},
      {"a", "b", "-l0.1", "-n1000"},             // one or the other
      {"a", "b", "-q", "-v"},
      {"a", "b", "-b", "-bs"},
      {"a", "b", "-r", "-b"},                    // textures need the raster
      {"a", "b", "-t", "--color", "c.ply"},      // text only
      {"a", "b", "--resume"},                    // without -o
      {"a", "b", "--threads", "0"},
      {"a", "b", "--threads", "two"},
      {"a", "b", "--memory-limit", "12X"},
      {"a", "b", "--memory-limit", "1M"},        // below the minimum
      {"a", "b", "--sign-from", "above"},
      {"a", "b", "--color", "c.png"},            // per-vertex colours are a PLY
      {"a", "b", "-b", "--color", "c.png"},
      {"a", "b", "--seed", "-3"},
      {"a", "b", "--json"},                      // missing value
  };
  for (const auto& args : bad) {
    std::string joined;
    for (const auto& a : args) joined += a + " ";
    EXPECT_THROW(parse(args), UsageError) << joined;
  }
  try {
    parse({"a", "b", "-l0"});
  } catch (const UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("--step must be > 0"), std::string::npos) << e.what();
  }
}

TEST(Options, HelpAndVersion) {
  EXPECT_THROW(parse({"--help"}), cli::Exit);
  EXPECT_THROW(parse({"-h"}), cli::Exit);
  EXPECT_THROW(parse({"--version"}), cli::Exit);
}

TEST(Options, QueryArguments) {
  auto q = cli::parse_query({"run.h5", "region", "--box", "-1", "-2.5", "-3", "1", "2", "3", "--side", "backward"});
  EXPECT_EQ(q.what, "region");
  EXPECT_DOUBLE_EQ(q.box[0], -1);
  EXPECT_DOUBLE_EQ(q.box[1], -2.5);
  EXPECT_EQ(q.side, "backward");
  q = cli::parse_query({"run.h5", "above", "0.01", "--out", "f.ply"});
  EXPECT_DOUBLE_EQ(q.threshold, 0.01);
  q = cli::parse_query({"run.h5", "histogram", "--bins", "64", "--signed", "--csv", "h.csv"});
  EXPECT_EQ(q.bins, 64u);
  EXPECT_TRUE(q.signed_histogram);
  EXPECT_THROW(cli::parse_query({"run.h5", "region", "--box", "1", "0", "0", "0", "1", "1"}), UsageError);  // min > max
  EXPECT_THROW(cli::parse_query({"run.h5", "frobnicate"}), UsageError);
  EXPECT_THROW(cli::parse_query({"run.h5", "summary", "--side", "left"}), UsageError);
  EXPECT_THROW(cli::parse_query({"run.h5", "colorize"}), UsageError);
  EXPECT_THROW(cli::parse_query({"run.h5", "above"}), UsageError);
  EXPECT_THROW(cli::parse_query({"run.h5", "histogram", "--bins", "0"}), UsageError);
}

}  // namespace
