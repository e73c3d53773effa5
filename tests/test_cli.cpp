// End-to-end checks of the metro binary: exit codes and one-line messages.

#include <gtest/gtest.h>

#include <filesystem>
#include <sys/stat.h>
#include <algorithm>

#include <random>
#include <regex>
#include <sstream>
#include <set>

#include "helpers.h"

using namespace metro::test;
using metro::Vec3;

namespace {

TEST(Cli, HelpListsEveryOptionWithAnExample) {
  RunResult r = run_metro("--help");
  EXPECT_EQ(r.code, 0);
  for (const char* opt : {"-l#",        "--step",         "-n#",         "--samples",
                          "-r",         "--montecarlo",   "-s",          "--symmetric",
                          "-a#",        "--crease-angle", "-e#",         "--max-error",
                          "-b",         "--texture",      "-bs",         "--signed-texture",
                          "-t",         "--text-only",    "-q",          "--quiet",
                          "-v",         "--verbose",      "-o",          "--output",
                          "--resume",   "--memory-limit", "--threads",   "--seed",
                          "--verify",   "--json",         "--color",     "-h",
                          "--help",     "--version",      "--sign-from", "--tmp-dir",
                          "--progress", "--max-valence",  "--max-distance", "--ignore-boundary", "Example"})
    EXPECT_NE(r.out.find(opt), std::string::npos) << opt;
  EXPECT_EQ(run_metro("stats --help").code, 0);
  EXPECT_NE(run_metro("query --help").out.find("histogram"), std::string::npos);
}

TEST(Cli, VersionNamesTheLibraries) {
  RunResult r = run_metro("--version");
  EXPECT_EQ(r.code, 0);
  for (const char* lib : {"metro 0.", "Embree 3.", "OpenVDB 10.", "HDF5 1.10.", "Boost 1.", "TBB 20"})
    EXPECT_NE(r.out.find(lib), std::string::npos) << lib << " in " << r.out;
}

TEST(Cli, UsageErrorsExitOneWithOneLine) {
  for (const char* args :
       {"a.ply", "a.ply b.ply -x", "a.ply b.ply -l0", "a.ply b.ply --threads 0", "stats", "stats a b", "query",
        "query r.h5 frobnicate", "a.ply b.ply --progress sometimes", "query r.h5 summary --progress"}) {
    RunResult r = run_metro(args);
    EXPECT_EQ(r.code, 1) << args;
    EXPECT_TRUE(std::regex_match(r.err, std::regex("metro: error: [^\n]+\n"))) << args << ": " << r.err;
  }
}

// --progress lines: on a non-terminal stderr, a line at each phase's start and at each
// tenth of it (never the same tenth twice), for batch logs; the report is unchanged.
TEST(Cli, ProgressLinesForBatchLogs) {
  Scratch s;
  const std::string a = s.write("a.ply", ply_ascii(grid(60, 60))),
                    b = s.write("b.ply", ply_ascii(grid(5, 5, 0.05, true)));
  const RunResult plain = run_metro(a + " " + b + " -q -s");
  const RunResult r = run_metro(a + " " + b + " -q -s --progress lines");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.out, plain.out);
  EXPECT_TRUE(plain.err.empty()) << plain.err;  // (the bar itself only on a terminal)
  std::istringstream in(r.err);
  std::string line;
  std::set<std::string> seen, mesh;
  int lines = 0;
  while (std::getline(in, line)) {
    ++lines;
    EXPECT_TRUE(std::regex_match(line, std::regex(R"(metro: \[ *[0-9.]+ s\] .+)"))) << line;
    const std::string what = line.substr(line.find(']') + 2);
    if (what.rfind("reading ", 0) == 0 && what.find('%') == std::string::npos) mesh.clear();  // each mesh's ingest
    EXPECT_TRUE(mesh.insert(what).second) << "twice: " << what;
    seen.insert(what);
  }
  for (const char* phase : {"reading ", "forward: sampling", "backward: sampling", "forward: vertices"})
    EXPECT_TRUE(std::any_of(seen.begin(), seen.end(), [&](const std::string& w) { return w.find(phase) == 0; }))
        << phase;
  EXPECT_TRUE(
      std::any_of(seen.begin(), seen.end(), [](const std::string& w) { return w.find("% (") != std::string::npos; }));
  EXPECT_GT(lines, 8);
  EXPECT_EQ(run_metro("stats " + a + " --progress lines").code, 0);
}

// Every bad-input fixture: exit 2 and "metro: error: FILE: line L: ..." (or byte B).
TEST(Cli, BadInputExitsTwoNamingFileAndPosition) {
  const std::pair<const char*, const char*> cases[] = {
      {"empty.ply", ": empty file"},
      {"garbage.bin", ": unrecognised format"},
      {"no_end_header.ply", ": line 9: unknown PLY header line"},
      {"unknown_format.ply", ": line 2: unknown PLY format"},
      {"truncated_ascii.ply", ": line 15: truncated"},
      {"truncated_binary.ply", ": byte \\d+: truncated"},
      {"index_out_of_range.ply", ": line 14: face 1: vertex index 3 out of range"},
      {"bad_index_binary.ply", ": byte \\d+: face 0: vertex index 7 out of range"},
      {"negative_index.ply", ": line 13: .*negative"},
      {"huge_count.ply", ": byte \\d+: the header declares"},
      {"nan_coordinate.ply", ": line 11: vertex 1 has a non-finite coordinate"},
      {"nan_binary.ply", ": byte \\d+: vertex 1 has a non-finite coordinate"},
      {"text_for_number.ply", ": line 11: expected a number"},
      {"two_vertex_face.ply", ": line 13: face 0 has 2 vertices"},
      {"trailing_data.ply", ": line 14: unexpected data"},
      {"index_out_of_range.off", ": line 8: face 1: vertex index 4 out of range"},
      {"inf_coordinate.off", ": line 5: vertex 1 has a non-finite coordinate"},
      {"truncated.off", ": line 2: the counts"},
      {"index_zero.obj", ": line 5: vertex index 0 out of range"},
      {"unknown_statement.obj", ": line 3: unknown OBJ statement"},
      {"truncated_binary.stl", ": byte 184: truncated"},
      {"bad_vertex.stl", ": line \\d+: expected a number"},
      {"index_out_of_range.iv", ": line 4: vertex index 3 out of range"},
      {"unclosed.iv", ": line 5: truncated"},
      {"index_out_of_range.raw", ": line 5: triangle 0: vertex index 5 out of range"},
      {"truncated.raw", ": byte 68: truncated"},
      {"missing.ply", ": cannot open: No such file or directory"},
  };
  for (const auto& [file, message] : cases) {
    std::string path = fixture(std::string("bad/") + file);
    RunResult r = run_metro("stats " + path);
    EXPECT_EQ(r.code, 2) << file;
    std::regex expected("metro: error: " + std::regex_replace(path, std::regex(R"([.^$|()\[\]{}*+?\\])"), R"(\$&)") +
                        message + "[^\n]*\n");
    EXPECT_TRUE(std::regex_match(r.err, expected)) << file << ": " << r.err;
    EXPECT_TRUE(r.out.empty()) << file;
  }
  // The comparison reads the same way: a bad second mesh is named.
  RunResult r = run_metro(fixture("bad/truncated.off") + " " + fixture("bad/nan_coordinate.ply"));
  EXPECT_EQ(r.code, 2);
}

TEST(Cli, StatsJsonHasEveryMeshKey) {
  Scratch s;
  std::string path = s.write("cube.ply", ply_ascii(cube()));
  RunResult r = run_metro("stats " + path + " --json -");
  EXPECT_EQ(r.code, 0);
  for (const char* k : {"\"file\"", "\"vertices\"", "\"faces\"", "\"area\"", "\"volume\"", "\"bbox_diagonal\"",
                        "\"diameter\"", "\"components\"", "\"orientable\"", "\"manifold\"", "\"closed\"",
                        "\"boundary_edges\"", "\"feature_edge_length\"", "\"crease_angle\"",
                        "\"unreferenced_vertices\"", "\"degenerate_faces\""})
    EXPECT_NE(r.out.find(k), std::string::npos) << k;
  EXPECT_NE(r.out.find("\"volume\": 1"), std::string::npos);
  // The text table, Figure 4 style.
  r = run_metro("stats " + path);
  EXPECT_NE(r.out.find("| Orientable"), std::string::npos);
  EXPECT_NE(r.out.find("| Volume"), std::string::npos);
}

}  // namespace

namespace {

// Regular files only: a FIFO without a writer used to block metro in open() for ever.
TEST(Cli, NonRegularInputsExitTwoAtOnce) {
  using namespace metro::test;
  Scratch s;
  const std::string fifo = s.path("fifo.ply");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  const std::string mesh = s.write("c.ply", ply_ascii(cube()));
  for (const std::string& bad : {fifo, std::string("/dev/null"), s.path("")}) {
    for (const std::string& args : {bad + " " + mesh, mesh + " " + bad, "stats " + bad}) {
      RunResult r = run_metro(args);
      EXPECT_EQ(r.code, 2) << args << ": " << r.err;
      EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << args << ": " << r.err;
      EXPECT_NE(r.err.find(bad.empty() ? "directory" : bad), std::string::npos) << r.err;
    }
  }
}

// A mesh named "-" is standard input (copied to the scratch directory, removed after):
// the same report as the file, named "-"; its errors name "-"; one mesh at most; no
// --resume.
TEST(Cli, StandardInputIsAMesh) {
  using namespace metro::test;
  Scratch s;
  const std::string a = s.write("a.ply", ply_ascii(grid(6, 6))), b = s.write("b.off", off(grid(5, 5, 0.05, true)));
  const std::string tmp = s.path("tmp");
  std::filesystem::create_directory(tmp);
  const std::string env = "TMPDIR=" + tmp;
  const RunResult file = run_metro(a + " " + b + " -q -s --json -");
  const RunResult piped = run_metro("- " + b + " -q -s --json - < " + a, env);
  ASSERT_EQ(file.code, 0) << file.err;
  ASSERT_EQ(piped.code, 0) << piped.err;
  auto from_forward = [](const std::string& j) {
    const std::size_t at = j.find("\"forward\"");
    return j.substr(at, j.find("\"timing\"") - at);
  };
  EXPECT_EQ(from_forward(piped.out), from_forward(file.out));
  EXPECT_NE(piped.out.find("\"file\":\"-\""), std::string::npos) << piped.out;
  const RunResult stats = run_metro("stats - --json - < " + b, env);
  EXPECT_EQ(stats.code, 0) << stats.err;
  EXPECT_NE(stats.out.find("\"file\": \"-\""), std::string::npos) << stats.out;
  const RunResult bad = run_metro("stats - < " + s.write("bad.ply", "ply\nformat ascii 1.0\nelement vertex 1\n"), env);
  EXPECT_EQ(bad.code, 2);
  EXPECT_EQ(bad.err, "metro: error: -: line 3: missing end_header: the file ends inside the PLY header\n");
  EXPECT_EQ(run_metro("- - < " + a).code, 1);
  EXPECT_EQ(run_metro("- " + b + " -o " + s.path("r.h5") + " --resume < " + a).code, 1);
  EXPECT_TRUE(std::filesystem::is_empty(tmp));  // the copies removed, after errors too
}

}  // namespace

namespace {

// Outputs are checked before any work, and a failed run leaves nothing behind.
TEST(Cli, OutputsCheckedFirstAndFailuresLeaveNothing) {
  using namespace metro::test;
  Scratch s;
  {
    // A disk full while the run file is created (4 KB of file size allowed: 8 blocks of
    // dash's 512 bytes): exit 3, no RUN.h5.part, no RUN.h5.tmp/.
    const std::string c = s.write("c.ply", ply_ascii(cube())), d = s.write("d.ply", ply_ascii(cube(1.1)));
    const RunResult full = run_metro(c + " " + d + " -q -o " + s.path("full.h5"), "ulimit -f 8;");
    EXPECT_EQ(full.code, 3) << full.err;
    EXPECT_EQ(std::count(full.err.begin(), full.err.end(), '\n'), 1) << full.err;
    for (const char* left : {"full.h5", "full.h5.part", "full.h5.tmp"})
      EXPECT_FALSE(std::filesystem::exists(s.path(left))) << left;
    // Full in the writer thread, after the creation (32 KB): one line (HDF5's error stack
    // is off in every thread; it printed 71 lines), exit 3, no crash at exit (HDF5 closed
    // the failed file in an atexit handler and crashed).
    const RunResult later = run_metro(c + " " + d + " -n 20000 -q -o " + s.path("later.h5"), "ulimit -f 64;");
    EXPECT_EQ(later.code, 3) << later.err;
    EXPECT_EQ(std::count(later.err.begin(), later.err.end(), '\n'), 1) << later.err;
    EXPECT_NE(later.err.find("File too large"), std::string::npos) << later.err;
  }
  const std::string mesh = s.write("c.ply", ply_ascii(cube()));
  for (const std::string& args : {mesh + " " + mesh + " -o " + s.path(""), mesh + " " + mesh + " --json /nonexistent/r.json",
                                  mesh + " " + mesh + " --color /nonexistent/c.ply", mesh + " " + mesh + " --tmp-dir /nonexistent",
                                  mesh + " " + mesh + " --html /nonexistent/r.html", mesh + " " + mesh + " --html " + s.path(""),
                                  // a query's outputs, before its run file is opened
                                  "query " + s.path("none.h5") + " report --html /nonexistent/r.html",
                                  "query " + s.path("none.h5") + " summary --json /nonexistent/r.json"}) {
    RunResult r = run_metro(args + (args.rfind("query", 0) == 0 ? " --no-progress" : " -q"));
    EXPECT_EQ(r.code, 3) << args << ": " << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  }
  // The HTML report's options go together (exit 1).
  for (const std::string& args : {mesh + " " + mesh + " --html-faces 10", mesh + " " + mesh + " -t --html " + s.path("p.html"),
                                  "query " + s.path("none.h5") + " report", "query " + s.path("none.h5") + " summary --html " + s.path("p.html")}) {
    RunResult u = run_metro(args + (args.rfind("query", 0) == 0 ? " --no-progress" : " -q"));
    EXPECT_EQ(u.code, 1) << args << ": " << u.err;
  }
  const std::string bad = s.write("bad.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_header\n");
  RunResult r = run_metro(bad + " " + mesh + " -q -o " + s.path("r.h5"));
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_FALSE(metro::file_exists(s.path("r.h5")));
  EXPECT_FALSE(metro::file_exists(s.path("r.h5.tmp")));
  EXPECT_FALSE(metro::file_exists(s.path("r.h5.part")));
}

// The number after `"key":` in the object `"side":{...}` of a JSON report (the first such
// key after the side's name).
double json_number(const std::string& json, const std::string& side, const std::string& key) {
  const std::size_t at = json.find("\"" + side + "\":");
  const std::size_t k = json.find("\"" + key + "\":", at == std::string::npos ? 0 : at);
  if (at == std::string::npos || k == std::string::npos) return NAN;
  return std::strtod(json.c_str() + k + key.size() + 3, nullptr);
}

// A polygon of 200,000 corners is a fan of slivers meeting at its first corner, which no
// grid separates: as the mesh measured against, every query tested 35,000 of them and the
// run took hours. It is refused at once (exit 2, naming the file and the vertex) unless
// --max-valence allows it; as the pivot it is compared, its bound's subdivision capped per
// face (a warning), in bounded time.
TEST(Cli, APolygonOfManyCornersIsRefusedAsTheMeshMeasuredAgainst) {
  Scratch s;
  PolyMesh plane = grid(32, 32, 0.01);
  for (Vec3& v : plane.vertices) v = {2 * v.x - 1, 2 * v.y - 1, v.z};  // [-1, 1]^2, above the disk
  const std::string above = s.write("plane.ply", ply_ascii(plane));
  const std::string fan = s.write("fan.ply", ply_float(disk_polygon(200000), true));
  for (const std::string& args : {above + " " + fan, fan + " " + above + " -s"}) {
    RunResult r = run_metro(args + " --memory-limit 64M -q");
    EXPECT_EQ(r.code, 2) << args << ": " << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    for (const std::string& part : {fan + ": vertex 0 is a corner of 199998 faces", std::string("--max-valence")})
      EXPECT_NE(r.err.find(part), std::string::npos) << r.err;
  }
  // Allowed, a smaller one gives the analytic maximum: the plane's corner (1, 1, 0.01)
  // over the polygon's corner at 45 degrees.
  const std::string small = s.write("small.ply", ply_float(disk_polygon(5000), true));
  EXPECT_EQ(run_metro(above + " " + small + " -q -n 2000").code, 2);
  RunResult ok = run_metro(above + " " + small + " -n 2000 --max-valence 0 --json -");
  ASSERT_EQ(ok.code, 0) << ok.err;
  const double c = std::sqrt(0.5);
  const double expect = metro::norm(Vec3{1, 1, double(float(0.01))} - Vec3{double(float(c)), double(float(c)), 0});
  EXPECT_NEAR(json_number(ok.out, "forward", "max"), expect, 1e-9);
  EXPECT_GE(json_number(ok.out, "forward", "upper"), json_number(ok.out, "forward", "max"));
  // As the pivot: every sliver is 0.01 below the plane; the bound holds, looser where the
  // subdivision stopped.
  const std::string pivot = s.write("pivot.ply", ply_float(disk_polygon(20000), true));
  RunResult p = run_metro(pivot + " " + above + " --json -");
  ASSERT_EQ(p.code, 0) << p.err;
  EXPECT_NEAR(json_number(p.out, "forward", "max"), double(float(0.01)), 1e-12);
  EXPECT_GE(json_number(p.out, "forward", "upper"), json_number(p.out, "forward", "max"));
  EXPECT_NE(p.err.find("subdivision limit"), std::string::npos) << p.err;
}

// The disk plan (pipeline/disk_plan.h): a run whose temporary files cannot fit stops before
// any work (exit 3, one line with the numbers, nothing left in --tmp-dir); one that fits
// reports the estimate beside the peak it had, and the estimate is not below it nor far
// above (it counts the sorts' runs unpacked: packed, this smooth grid's take 0.6-0.7 of
// that). In memory there is nothing to check.
// --align and --transform-a/-b: the matrices in the JSON (meshes[*].transform) and the
// text report; a mirror keeps a closed mesh's volume positive; an input the registration
// file does not name is taken as in its frame, with a warning; one naming neither input,
// or a mesh placed twice, is a usage error (exit 1, one line).
TEST(Cli, MeshesPlacedByMatricesAndRegistrationFiles) {
  Scratch s;
  const std::string a = s.write("a.ply", ply_ascii(cube())), b = s.write("b.ply", ply_ascii(cube(1.1)));
  const std::string conf = s.write("reg.conf", "bmesh a.ply 0.5 0 0 0 0 0 1\n");
  RunResult r = run_metro(a + " " + b + " --align " + conf + " --json -");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("metro: warning: " + b + " is not named in " + conf + ": taken as already in its frame"),
            std::string::npos) << r.err;
  EXPECT_NE(r.out.find("\"bbox_min\":[0.5,0,0]"), std::string::npos) << r.out;  // moved by 0.5 along x
  EXPECT_NE(r.out.find("\"transform\":[1,0,0,0.5,0,1,0,0,0,0,1,0,0,0,0,1]}"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("\"transform\":null}"), std::string::npos) << r.out;
  const RunResult text = run_metro(a + " " + b + " --align " + conf);
  EXPECT_NE(text.out.find("Mesh1 read through the matrix (row-major) 1 0 0 0.5 0 1 0 0 0 0 1 0 0 0 0 1"),
            std::string::npos) << text.out;
  // A mirror: the faces reversed with it, the volume stays that of the cube.
  r = run_metro(a + " " + b + " --transform-a '-1 0 0 0, 0 1 0 0, 0 0 1 0, 0 0 0 1' --json -");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("\"volume\":1,"), std::string::npos) << r.out;
  // @FILE holds the numbers.
  const std::string m = s.write("m.txt", "2 0 0 0\n0 2 0 0\n0 0 2 0\n0 0 0 1\n");
  r = run_metro(a + " " + b + " --transform-b @" + m + " --json -");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("\"volume\":10.64"), std::string::npos) << r.out;  // (2 x 1.1)^3
  for (const std::string& bad : {a + " " + b + " --align " + s.write("none.conf", "bmesh c.ply 0 0 0 0 0 0 1\n"),
                                 a + " " + b + " --align " + conf + " --transform-a '1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1'",
                                 a + " " + b + " --transform-a '1 0 0 0 0 1 0 0 0 0 1 0 0 0 0'",
                                 a + " " + b + " --transform-b @" + s.path("missing.txt")}) {
    const RunResult e = run_metro(bad);
    EXPECT_EQ(e.code, 1) << bad << ": " << e.err;
    EXPECT_TRUE(std::regex_match(e.err, std::regex("metro: error: [^\n]+\n"))) << bad << ": " << e.err;
  }
}

TEST(Cli, TheScratchDiskIsCheckedBeforeAnyWork) {
  Scratch s;
  const std::string a = s.write("a.ply", ply_float(faces_shuffled(triangulated(grid(350, 350, 0, true)), 7)));
  const std::string b = s.write("b.ply", ply_float(faces_shuffled(triangulated(grid(350, 350, 0.01, true)), 7)));
  const std::string dir = s.path("tmp");
  std::filesystem::create_directory(dir);
  for (const std::string& args : {a + " " + b + " -s -q", "stats " + a}) {
    RunResult r = run_metro(args + " --memory-limit 32M --tmp-dir " + dir, "METRO_TEST_FREE_BYTES=1000000");
    EXPECT_EQ(r.code, 3) << args << ": " << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    for (const std::string& part : {dir + ": 0.0 GB free", std::string("need about"), std::string("245000")})
      EXPECT_NE(r.err.find(part), std::string::npos) << r.err;
    EXPECT_TRUE(std::filesystem::is_empty(dir)) << args;
  }
  RunResult ok = run_metro(a + " " + b + " -s -n 20000 --memory-limit 32M --tmp-dir " + dir + " --json -");
  ASSERT_EQ(ok.code, 0) << ok.err;
  const double peak = json_number(ok.out, "timing", "scratch_peak_bytes");
  const double estimate = json_number(ok.out, "timing", "scratch_estimate_bytes");
  EXPECT_GT(peak, 25e6);  // (out of core: the stores, 9.8 MB each, and the ingest's sorts)
  EXPECT_GE(estimate, peak);
  // (The peak is the second mesh's ingest beside the first's store: 31.1 MB for an
  // estimate of 53.1 MB, which counts the stars' runs as if they did not compress.)
  EXPECT_LE(estimate, 2.0 * peak) << "peak " << peak;
  RunResult memory = run_metro(a + " " + b + " --json -", "METRO_TEST_FREE_BYTES=0");
  ASSERT_EQ(memory.code, 0) << memory.err;
  EXPECT_EQ(json_number(memory.out, "timing", "scratch_estimate_bytes"), 0.0);
}

}  // namespace
