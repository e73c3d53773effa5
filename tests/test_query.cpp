// metro query on a real run file: bun_zipper against bun_zipper_res3, both ways.

#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <cmath>
#include <sstream>
#include <thread>

#include "helpers.h"
#include "metro/answers/query.h"
#include "metro/io/mesh_reader.h"
#include "metro/run/run_file.h"

using namespace metro;
using namespace metro::test;

namespace {

class Query : public ::testing::Test {
protected:
  static void SetUpTestSuite() {
    if (!have_datasets()) return;
    dir_ = new Scratch();
    const std::string d = datasets() + "/stanford_bunny/reconstruction/";
    RunResult r = run_metro(d + "bun_zipper.ply " + d + "bun_zipper_res3.ply -s -q -o " + run() + " --json " + dir_->path("cmp.json"));
    ASSERT_EQ(r.code, 0) << r.err;
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  void SetUp() override {
    if (!have_datasets()) GTEST_SKIP();
  }
  static std::string run() { return dir_->path("run.h5"); }
  static std::string path(const std::string& n) { return dir_->path(n); }
  static RunResult query(const std::string& args) { return run_metro("query " + run() + " " + args); }
  static RunResult python(const std::string& code) { return run_python(code); }
  static Scratch* dir_;
};
Scratch* Query::dir_ = nullptr;

std::uint64_t json_count(const std::string& json, const std::string& side, const std::string& key) {
  auto at = json.find("\"" + side + "\"");
  at = json.find("\"" + key + "\":", at) + key.size() + 3;
  while (json[at] == ' ') ++at;
  return std::stoull(json.substr(at));
}

TEST_F(Query, SummaryEqualsTheCompareReport) {
  RunResult r = query("summary --json -");
  ASSERT_EQ(r.code, 0) << r.err;
  // The compare report up to its "timing", and the summary up to its end, are the same.
  auto trim = [](std::string s) {
    while (!s.empty() && (s.back() == ' ' || s.back() == '\n' || s.back() == ',' || s.back() == '}')) s.pop_back();
    return s;
  };
  EXPECT_EQ(trim(r.out), trim(without_timing(read_file(path("cmp.json")))));
  EXPECT_GT(r.out.size(), 1000u);
  r = query("summary");
  EXPECT_NE(r.out.find("Hausdorff distance"), std::string::npos);
}

TEST_F(Query, HistogramCountsAddUpAndThePlotIsAnImage) {
  for (const char* side : {"forward", "backward"}) {
    SCOPED_TRACE(side);
    RunResult r = query(std::string("histogram --side ") + side + " --bins 64 --csv " + path("h.csv") + " --png " + path("h.png"));
    ASSERT_EQ(r.code, 0) << r.err;
    std::istringstream csv(read_file(path("h.csv")));
    std::string line;
    std::getline(csv, line);
    EXPECT_EQ(line, "lower,upper,samples,area");
    std::uint64_t total = 0;
    int rows = 0;
    double last_upper = -1;
    while (std::getline(csv, line)) {
      double lo, hi, area;
      unsigned long long n;
      ASSERT_EQ(std::sscanf(line.c_str(), "%lf,%lf,%llu,%lf", &lo, &hi, &n, &area), 4) << line;
      if (rows > 0) {
        EXPECT_DOUBLE_EQ(lo, last_upper);
      }
      last_upper = hi;
      total += n;
      ++rows;
    }
    EXPECT_EQ(rows, 64);
    EXPECT_EQ(total, json_count(read_file(path("cmp.json")), side, "samples"));
    const std::string png = read_file(path("h.png"));
    ASSERT_GT(png.size(), 33u);
    EXPECT_EQ(png.substr(1, 3), "PNG");
    RunResult p = python("import open3d as o3d, numpy as np\nim = np.asarray(o3d.io.read_image('" + path("h.png") +
                         "'))\nprint(im.shape, int(im.min()), int(im.max()))\n");
    EXPECT_EQ(p.code, 0) << p.err;
    EXPECT_NE(p.out.find("(540, 900, 3) 0 255"), std::string::npos) << p.out;
  }
  RunResult s = query("histogram --signed --bins 10 --max-error 0.001");
  ASSERT_EQ(s.code, 0);
  EXPECT_EQ(s.out.substr(0, 31), "lower,upper,samples,area\n-0.001");
}

TEST_F(Query, VertexColoursOnePerPivotVertex) {
  RunResult r = query("colorize --out " + path("v.ply"));
  ASSERT_EQ(r.code, 0) << r.err;
  IndexedMesh m = read_mesh(path("v.ply"));
  EXPECT_EQ(m.vertices.size(), 35947u);
  EXPECT_EQ(m.faces.size(), 69451u);
  const std::string head = read_file(path("v.ply")).substr(0, 400);
  for (const char* p : {"property uchar red", "property uchar green", "property uchar blue", "property float quality"})
    EXPECT_NE(head.find(p), std::string::npos) << p;
  RunResult p = python("import open3d as o3d\nm = o3d.io.read_triangle_mesh('" + path("v.ply") +
                       "')\nprint(len(m.vertices), len(m.vertex_colors), len(m.triangles))\n");
  EXPECT_EQ(p.out, "35947 35947 69451\n") << p.err;
  // The backward side colours the other mesh.
  ASSERT_EQ(query("colorize --side backward --out " + path("vb.ply")).code, 0);
  EXPECT_EQ(read_mesh(path("vb.ply")).vertices.size(), 1889u);
}

TEST_F(Query, TexturesLoadWithUvsAndAnImage) {
  for (const char* mode : {"texture", "signed-texture"}) {
    SCOPED_TRACE(mode);
    const std::string out = path(std::string(mode) + ".obj");
    RunResult r = query(std::string("colorize --mode ") + mode + " --out " + out);
    ASSERT_EQ(r.code, 0) << r.err;
    RunResult p = python("import open3d as o3d\nm = o3d.io.read_triangle_mesh('" + out +
                         "', True)\nprint(len(m.triangles), m.has_triangle_uvs(), len(m.triangle_uvs), len(m.textures),"
                         " m.textures[0].dimension() if m.textures else 0)\nuv = __import__('numpy').asarray(m.triangle_uvs)\n"
                         "print(uv.min() >= 0, uv.max() <= 1)\n");
    EXPECT_EQ(p.out, "69451 True 208353 1 2\nTrue True\n") << p.err;
  }
  // The PLY form: texture coordinates per face and the atlas named in the header (Open3D
  // 0.16 does not read PLY texture coordinates; MeshLab does).
  RunResult r = query("colorize --mode texture --out " + path("t.ply"));
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string head = read_file(path("t.ply")).substr(0, 600);
  EXPECT_NE(head.find("comment TextureFile t_0.png"), std::string::npos) << head;
  EXPECT_NE(head.find("property list uchar float texcoord"), std::string::npos);
  EXPECT_EQ(read_file(path("t_0.png")).substr(1, 3), "PNG");
  EXPECT_EQ(read_mesh(path("t.ply")).faces.size(), 69451u);
}

TEST_F(Query, RegionOverTheWholeBoxIsTheWholeSide) {
  const std::string cmp = read_file(path("cmp.json"));
  RunSummary s = RunFile::open_read(run())->summary();
  const Box3 b = s.a.bbox;
  char box[256];
  std::snprintf(box, sizeof box, "%.17g %.17g %.17g %.17g %.17g %.17g", b.lo.x, b.lo.y, b.lo.z, b.hi.x, b.hi.y, b.hi.z);
  RunResult r = query(std::string("region --json - --box ") + box);
  ASSERT_EQ(r.code, 0) << r.err;
  // The forward SIDE object of the report, key by key (a region has the samples alone: its
  // maxima are the samples', the report's include the vertices, checked below).
  auto fwd = cmp.find("\"forward\"");
  for (const char* k : {"samples", "samples_positive", "samples_negative", "area_sampled", "mean", "mean_positive",
                        "mean_negative", "rms", "rms_positive", "rms_negative", "volume_positive", "volume_negative",
                        "volume_total"}) {
    std::string key = std::string("\"") + k + "\":";
    auto a = cmp.find(key, fwd);
    auto v = r.out.find(std::string("\"") + k + "\": ");
    ASSERT_NE(v, std::string::npos) << k;
    std::string expect = cmp.substr(a + key.size(), cmp.find_first_of(",}", a) - a - key.size());
    std::string got = r.out.substr(v + key.size() + 1, r.out.find_first_of(",\n", v) - v - key.size() - 1);
    EXPECT_EQ(got, expect) << k;
  }
  for (const char* k : {"max", "max_positive", "max_negative"}) {
    const std::string key = std::string("\"") + k + "\":";
    const double report = std::stod(cmp.substr(cmp.find(key, fwd) + key.size()));
    const double region = std::stod(r.out.substr(r.out.find(std::string("\"") + k + "\": ") + key.size() + 1));
    EXPECT_LE(region, report) << k;
    EXPECT_GT(region, 0.5 * report) << k;
  }
  // A small box reads fewer chunks and finds fewer samples.
  std::snprintf(box, sizeof box, "%.17g %.17g %.17g %.17g %.17g %.17g", b.lo.x, b.lo.y, b.lo.z, b.center().x, b.center().y,
                b.center().z);
  r = query(std::string("region --json - --box ") + box);
  ASSERT_EQ(r.code, 0);
  EXPECT_LT(std::stoull(r.out.substr(r.out.find("\"samples\": ") + 11)), json_count(cmp, "forward", "samples"));
}

TEST_F(Query, AboveCountsFacesAndWritesThem) {
  RunResult r = query("above 0.002 --json - --out " + path("above.ply"));
  ASSERT_EQ(r.code, 0) << r.err;
  const auto faces = std::stoull(r.out.substr(r.out.find("\"faces\":") + 8));
  EXPECT_GT(faces, 0u);
  EXPECT_EQ(read_mesh(path("above.ply")).faces.size(), faces);
  const auto ids = std::count(r.out.begin() + static_cast<long>(r.out.find("face_ids")), r.out.end(), ',') + 1;
  EXPECT_EQ(static_cast<std::uint64_t>(ids), faces);
  r = query("above 1 --json -");
  EXPECT_NE(r.out.find("\"samples\":0"), std::string::npos) << r.out;
}

TEST_F(Query, BadQueries) {
  EXPECT_EQ(run_metro("query " + path("missing.h5") + " summary").code, 2);
  EXPECT_EQ(run_metro("query " + path("cmp.json") + " summary").code, 2);  // not HDF5
  EXPECT_EQ(query("summary --side sideways").code, 1);
  EXPECT_EQ(query("region --box 1 0 0 0 1 1").code, 1);
  EXPECT_EQ(query("frobnicate").code, 1);
  RunResult r = query("colorize --mode vertex --out " + path("x.obj"));
  EXPECT_EQ(r.code, 1);
  // A run without -s has no backward side.
  Scratch s;
  std::string c = s.write("c.ply", ply_ascii(cube()));
  ASSERT_EQ(run_metro(c + " " + c + " -q -o " + s.path("f.h5")).code, 0);
  r = run_metro("query " + s.path("f.h5") + " summary --side backward");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("no backward side"), std::string::npos) << r.err;
  // An HDF5 file that is not a run file.
  std::string other = path("summary_other.h5");
  RunResult w = python("import h5py\nwith h5py.File('" + other + "', 'w') as f: f['x'] = [1, 2, 3]\n");
  ASSERT_EQ(w.code, 0) << w.err;
  r = run_metro("query " + other + " summary");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("not a metro run file"), std::string::npos) << r.err;
}

TEST_F(Query, AnUnfinishedRunNeedsPartial) {
  const std::string d = datasets() + "/stanford_bunny/reconstruction/";
  const std::string run = path("partial.h5");
  std::string cmd = std::string(METRO_EXE) + " " + d + "bun_zipper.ply " + d + "bun_zipper_res3.ply -s -l0.05 -q --memory-limit 32M -o " + run;
  // Start it, stop it at its forward side's tenth chunk with SIGKILL (METRO_TEST_SIGNAL).
  pid_t pid = fork();
  if (pid == 0) {
    setenv("METRO_TEST_SIGNAL", "KILL 10 forward: sampling", 1);
    execl("/bin/sh", "sh", "-c", ("exec " + cmd + " >/dev/null 2>&1").c_str(), nullptr);
    _exit(127);
  }
  int status;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status)) << "the run finished before it could be stopped";
  RunResult r = run_metro("query " + run + " summary");
  EXPECT_EQ(r.code, 4);
  EXPECT_NE(r.err.find("--partial"), std::string::npos) << r.err;
  r = run_metro("query " + run + " summary --partial --json -");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("\"partial\": \"partial: "), std::string::npos);
  EXPECT_NE(r.err.find("partial:"), std::string::npos);
  r = run_metro("query " + run + " histogram --partial --bins 8");
  EXPECT_EQ(r.code, 0) << r.err;
  r = run_metro("query " + run + " colorize --partial --out " + path("partial.ply"));
  EXPECT_EQ(r.code, 0) << r.err;
}

// Error regions: a sheet with two bumps of different heights over a plane. The faces
// above E form two regions (faces sharing an edge), the taller first; their face counts
// add up to above's, their areas to the selected faces', each centroid inside its box and
// each box around its bump. A soup of the same sheet (no shared vertex indices) gives the
// same regions: faces join by their corners' coordinates.
TEST(Regions, TwoBumpsAreTwoRegionsWorstFirst) {
  Scratch s;
  PolyMesh sheet = triangulated(grid(40, 40));
  const Vec3 tall{0.3, 0.3, 0}, low{0.7, 0.65, 0};
  for (auto& v : sheet.vertices) {
    const double dt = std::hypot(v.x - tall.x, v.y - tall.y), dl = std::hypot(v.x - low.x, v.y - low.y);
    if (dt < 0.1) v.z = static_cast<float>(0.04 * (1 - dt / 0.1));
    if (dl < 0.1) v.z = static_cast<float>(0.02 * (1 - dl / 0.1));
  }
  PolyMesh soup;
  for (const auto& f : sheet.faces) {
    std::vector<std::uint32_t> g;
    for (auto k : f) {
      g.push_back(static_cast<std::uint32_t>(soup.vertices.size()));
      soup.vertices.push_back(sheet.vertices[k]);
    }
    soup.faces.push_back(g);
  }
  const std::string b = s.write("plane.ply", ply_ascii(triangulated(grid(1, 1))));
  for (const char* name : {"sheet.ply", "soup.ply"}) {
    SCOPED_TRACE(name);
    const std::string a = s.write(name, ply_float(std::string(name) == "sheet.ply" ? sheet : soup));
    const std::string run = s.path(std::string(name) + ".h5");
    ASSERT_EQ(run_metro(a + " " + b + " -q -o " + run).code, 0);
    const auto rf = RunFile::open_read(run);
    const double E = 0.005;
    const AboveResult above = query_above(*rf, Side::forward, E, false, ~std::uint64_t(0), 64 << 20, "");
    const std::vector<ErrorRegion> regions = query_regions(*rf, Side::forward, above.face_ids, a, 64 << 20, "");
    ASSERT_EQ(regions.size(), 2u);
    EXPECT_EQ(regions[0].faces + regions[1].faces, above.faces);
    EXPECT_GT(regions[0].max, regions[1].max);
    EXPECT_GT(regions[0].max, 0.02);
    for (const ErrorRegion& r : regions) {
      const Vec3& bump = &r == &regions[0] ? tall : low;
      for (int k = 0; k < 2; ++k) {
        EXPECT_LE(r.lo[k], r.centroid[k]);
        EXPECT_LE(r.centroid[k], r.hi[k]);
        EXPECT_LT(r.lo[k], bump[k]);
        EXPECT_GT(r.hi[k], bump[k]);
        EXPECT_NEAR(r.centroid[k], bump[k], 0.03);
      }
      EXPECT_GT(r.area, 0);
    }
    // The CLI: the table and the JSON.
    const RunResult q = run_metro("query " + run + " above 0.005 --regions");
    EXPECT_EQ(q.code, 0) << q.err;
    EXPECT_NE(q.out.find("2 regions"), std::string::npos) << q.out;
  }
}

}  // namespace
