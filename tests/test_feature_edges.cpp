// The feature-edge distance (--feature-edges, the paper's §4; docs/algorithms.md): the
// edges found (a cube's twelve, a soup's too, none over a crease angle of 100), the segment
// index against a brute force and against Embree's rtcPointQuery on random segments and on
// the bunny's feature edges, every sample against a brute force over the other's edges,
// and the figures of two analytic cases: a cube against a cube with one edge moved by 0.1,
// and against a cube with one edge bevelled by 0.2 (offset 0.2; 45° at the bevel's ends).

#include <gtest/gtest.h>

#include <embree3/rtcore.h>

#include <cmath>
#include <random>

#include "helpers.h"
#include "metro/compare/feature_side.h"
#include "metro/index/segment_index.h"
#include "metro/ingest/feature_edges.h"
#include "metro/ingest/ingest.h"

using namespace metro;
using namespace metro::test;

namespace {

constexpr double kDeg = 180.0 / M_PI;

// Faces turned so that each looks away from `center` (the shapes here are convex).
PolyMesh outward(PolyMesh m, const Vec3& center) {
  for (auto& f : m.faces) {
    Vec3 n, c;
    for (std::size_t k = 0; k < f.size(); ++k) {
      n += cross(m.vertices[f[k]], m.vertices[f[(k + 1) % f.size()]]);
      c += m.vertices[f[k]];
    }
    if (dot(n, c / double(f.size()) - center) < 0) std::reverse(f.begin(), f.end());
  }
  return m;
}

// The unit cube with the edge at y = 1, z = 1 moved to y = 1 + d.
PolyMesh moved_cube(double d) {
  PolyMesh m = cube();
  for (std::uint32_t i : {6u, 7u}) m.vertices[i].y += d;
  return m;
}

// The unit cube with the edge at y = 1, z = 1 bevelled: cut by the plane y + z = 2 - b.
PolyMesh bevelled_cube(double b) {
  PolyMesh m;
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0},          // bottom 0-3
                {0, 0, 1}, {1, 0, 1}, {1, 1 - b, 1}, {0, 1 - b, 1},  // top 4-7
                {1, 1, 1 - b}, {0, 1, 1 - b}};                       // back, under the bevel 8-9
  m.faces = {{0, 3, 2, 1}, {4, 5, 6, 7}, {0, 1, 5, 4}, {2, 3, 9, 8}, {7, 6, 8, 9}, {1, 2, 8, 6, 5}, {0, 4, 7, 9, 3}};
  return outward(triangulated(m), {0.5, 0.5, 0.5});
}

struct Mesh {
  IngestResult r;
  Mesh(Scratch& s, const std::string& name, const std::string& data) {
    IngestOptions io;
    io.build_store = true;
    r = ingest_mesh(s.write(name, data), io, s.dir());
  }
  const TriangleStore& store() const { return *r.store; }
};

std::vector<FeatureSegment> features_of(const TriangleStore& t, double crease, Scratch& s, std::size_t memory = 1 << 26) {
  std::vector<FeatureSegment> all;
  for_each_feature_edge(t, crease, memory, s.dir(), Control(),
                        [&](const std::vector<FeatureSegment>& b) { all.insert(all.end(), b.begin(), b.end()); });
  return all;
}

// The distance from p to [a, b] in long double, by its own formula.
long double brute_distance(const Vec3& p, const FeatureSegment& s) {
  const long double dx = s.b.x - s.a.x, dy = s.b.y - s.a.y, dz = s.b.z - s.a.z;
  const long double px = p.x - s.a.x, py = p.y - s.a.y, pz = p.z - s.a.z;
  long double t = (px * dx + py * dy + pz * dz) / (dx * dx + dy * dy + dz * dz);
  t = std::min<long double>(1, std::max<long double>(0, t));
  const long double ex = px - t * dx, ey = py - t * dy, ez = pz - t * dz;
  return std::sqrt(ex * ex + ey * ey + ez * ez);
}
long double brute_nearest(const Vec3& p, const std::vector<FeatureSegment>& segs) {
  long double best = INFINITY;
  for (const FeatureSegment& s : segs) best = std::min(best, brute_distance(p, s));
  return best;
}

// Embree's nearest segment: a user geometry whose point query measures the segments.
class EmbreeSegments {
public:
  explicit EmbreeSegments(const std::vector<FeatureSegment>& segs) : segs_(segs) {
    device_ = rtcNewDevice(nullptr);
    scene_ = rtcNewScene(device_);
    RTCGeometry g = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_USER);
    rtcSetGeometryUserPrimitiveCount(g, static_cast<unsigned>(segs.size()));
    rtcSetGeometryUserData(g, this);
    rtcSetGeometryBoundsFunction(g, &bounds, this);
    rtcSetGeometryPointQueryFunction(g, &query);
    rtcCommitGeometry(g);
    rtcAttachGeometry(scene_, g);
    rtcReleaseGeometry(g);
    rtcCommitScene(scene_);
  }
  ~EmbreeSegments() {
    rtcReleaseScene(scene_);
    rtcReleaseDevice(device_);
  }
  double nearest(const Vec3& p) const {
    RTCPointQuery q;
    q.x = static_cast<float>(p.x);
    q.y = static_cast<float>(p.y);
    q.z = static_cast<float>(p.z);
    q.time = 0;
    q.radius = INFINITY;
    RTCPointQueryContext ctx;
    rtcInitPointQueryContext(&ctx);
    State st{this, p, INFINITY};
    rtcPointQuery(scene_, &q, &ctx, &query, &st);
    return st.best;
  }

private:
  struct State {
    const EmbreeSegments* self;
    Vec3 p;
    double best;
  };
  static float down(double x) { return std::nextafter(static_cast<float>(x), -INFINITY); }
  static float up(double x) { return std::nextafter(static_cast<float>(x), INFINITY); }
  static void bounds(const RTCBoundsFunctionArguments* args) {
    const auto* self = static_cast<const EmbreeSegments*>(args->geometryUserPtr);
    const FeatureSegment& s = self->segs_[args->primID];
    RTCBounds* b = args->bounds_o;
    b->lower_x = down(std::min(s.a.x, s.b.x));
    b->lower_y = down(std::min(s.a.y, s.b.y));
    b->lower_z = down(std::min(s.a.z, s.b.z));
    b->upper_x = up(std::max(s.a.x, s.b.x));
    b->upper_y = up(std::max(s.a.y, s.b.y));
    b->upper_z = up(std::max(s.a.z, s.b.z));
  }
  static bool query(RTCPointQueryFunctionArguments* args) {
    auto* st = static_cast<State*>(args->userPtr);
    const FeatureSegment& s = st->self->segs_[args->primID];
    const double d = static_cast<double>(brute_distance(st->p, s));
    if (!(d < st->best)) return false;
    st->best = d;
    // (The query point is p rounded to float: the radius leaves room for it.)
    args->query->radius = up(d + 1e-6 * (1 + norm(st->p)));
    return true;
  }
  const std::vector<FeatureSegment>& segs_;
  RTCDevice device_;
  RTCScene scene_;
};

// Every sample of a side against a brute force over the other's edges (the positions are
// the rows' float32), and its weight and angle in range; returns the rows' count.
std::uint64_t check_rows(const TriangleStore& pivot, const TriangleStore& other, const FeatureParams& p, Scratch& s,
                         const std::vector<FeatureSegment>& other_edges, FeatureStats& out) {
  std::uint64_t rows = 0;
  double worst = 0;
  out = feature_side(pivot, other, p, s.dir(), Control(), "test", [&](const FeatureRows& r) {
    for (std::size_t i = 0; i < r.size(); ++i) {
      const Vec3 q{r.position[3 * i], r.position[3 * i + 1], r.position[3 * i + 2]};
      worst = std::max(worst, std::fabs(static_cast<double>(brute_nearest(q, other_edges)) - r.distance[i]));
      EXPECT_GT(r.weight[i], 0);
      EXPECT_LE(r.weight[i], p.h * (1 + 1e-12));
      EXPECT_GE(r.angle[i], 0);
      EXPECT_LE(r.angle[i], 90);
    }
    rows += r.size();
  });
  EXPECT_LT(worst, 1e-6);  // the float32 rounding of the positions
  return rows;
}

FeatureParams params(double h) {
  FeatureParams p;
  p.h = h;
  p.sort_memory = std::size_t(64) << 20;
  p.index_memory = std::size_t(64) << 20;
  return p;
}

}  // namespace

TEST(FeatureEdges, ACubeHasTwelveAndASoupTheSame) {
  Scratch s;
  const Mesh indexed(s, "c.ply", ply_ascii(cube())), soup(s, "c.stl", stl_binary(cube()));
  for (const Mesh* m : {&indexed, &soup}) {
    const std::vector<FeatureSegment> e = features_of(m->store(), 30, s);
    ASSERT_EQ(e.size(), 12u);
    double length = 0;
    for (const FeatureSegment& f : e) {
      length += norm(f.b - f.a);
      EXPECT_TRUE(std::tie(f.a.x, f.a.y, f.a.z) < std::tie(f.b.x, f.b.y, f.b.z));
    }
    EXPECT_DOUBLE_EQ(length, 12);
    EXPECT_TRUE(features_of(m->store(), 100, s).empty());  // the cube's 90° are under 100°
  }
  // A flat square: only its border (the diagonals are flat), whatever the crease.
  const Mesh square(s, "sq.ply", ply_ascii(triangulated(grid(3, 3))));
  for (double crease : {1.0, 30.0, 179.0}) {
    double length = 0;
    for (const FeatureSegment& f : features_of(square.store(), crease, s)) length += norm(f.b - f.a);
    EXPECT_NEAR(length, 4, 1e-6) << crease;
  }
}

TEST(FeatureEdges, TheSortOnDiskGivesTheSameEdges) {
  Scratch s;
  const Mesh m(s, "b.ply", ply_ascii(triangulated(grid(150, 150, 0, true))));
  // A crease of 0: every edge (67,800; the sort of their 135,000 half-edges in 1 MiB spills).
  const std::vector<FeatureSegment> big = features_of(m.store(), 0, s), small = features_of(m.store(), 0, s, 1 << 20);
  ASSERT_EQ(big.size(), 3u * 150 * 150 + 2 * 150);
  ASSERT_EQ(big.size(), small.size());
  for (std::size_t i = 0; i < big.size(); ++i) {
    ASSERT_EQ(big[i].a, small[i].a) << i;
    ASSERT_EQ(big[i].b, small[i].b) << i;
  }
}

TEST(FeatureEdges, TheSegmentIndexAgreesWithBruteForceAndEmbree) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1, 1), len(-0.05, 0.05);
  std::vector<FeatureSegment> segs;
  for (int i = 0; i < 3000; ++i) {
    const Vec3 a{u(rng), u(rng), u(rng)};
    Vec3 b = a + Vec3{len(rng), len(rng), len(rng)};
    segs.push_back(std::tie(a.x, a.y, a.z) < std::tie(b.x, b.y, b.z) ? FeatureSegment{a, b} : FeatureSegment{b, a});
  }
  const SegmentIndex index(segs);
  const EmbreeSegments embree(segs);
  double worst_brute = 0, worst_embree = 0;
  for (int i = 0; i < 4000; ++i) {
    const double r = i % 4 == 0 ? 4.0 : 1.1;  // some far outside
    const Vec3 p{r * u(rng), r * u(rng), r * u(rng)};
    const SegmentIndex::Hit h = index.nearest(p, Vec3{u(rng), u(rng), u(rng)});
    worst_brute = std::max(worst_brute, std::fabs(h.distance - static_cast<double>(brute_nearest(p, segs))));
    worst_embree = std::max(worst_embree, std::fabs(h.distance - embree.nearest(p)));
    EXPECT_EQ(point_segment(p, segs[h.segment].a, segs[h.segment].b), h.distance);
  }
  EXPECT_LT(worst_brute, 1e-14);
  EXPECT_LT(worst_embree, 1e-14);
  EXPECT_EQ(SegmentIndex({}).nearest({0, 0, 0}).distance, INFINITY);
}

TEST(FeatureEdges, TheSegmentIndexAgreesWithEmbreeOnTheBunny) {
  if (!have_datasets()) GTEST_SKIP();
  Scratch s;
  IngestOptions io;
  io.build_store = true;
  const IngestResult bunny = ingest_mesh(datasets() + "/stanford_bunny/reconstruction/bun_zipper.ply", io, s.dir());
  const std::vector<FeatureSegment> segs = features_of(*bunny.store, 30, s);
  ASSERT_GT(segs.size(), 1000u);
  const SegmentIndex index(segs);
  const EmbreeSegments embree(segs);
  std::vector<StoredTriangle> tris;
  bunny.store->read(0, 2000, tris);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-0.01, 0.01);
  double worst = 0;
  for (const StoredTriangle& t : tris) {
    const Vec3 p = t.v[0] + Vec3{u(rng), u(rng), u(rng)};  // near the surface, off it
    worst = std::max(worst, std::fabs(index.nearest(p).distance - embree.nearest(p)));
  }
  EXPECT_LT(worst, 1e-14);
}

TEST(FeatureEdges, ACubeAgainstACubeWithAnEdgeMoved) {
  Scratch s;
  const double d = 0.1, h = 0.0002;
  const Mesh a(s, "a.ply", ply_ascii(cube())), b(s, "b.ply", ply_ascii(moved_cube(d)));
  FeatureStats f, g;
  const std::vector<FeatureSegment> ea = features_of(a.store(), 30, s), eb = features_of(b.store(), 30, s);
  ASSERT_EQ(eb.size(), 12u);
  EXPECT_EQ(check_rows(a.store(), b.store(), params(h), s, eb, f), f.samples);
  EXPECT_GE(f.samples, 60000u);  // 5000 an edge, one more if 1 / h rounds up
  EXPECT_LE(f.samples, 60012u);
  EXPECT_EQ(check_rows(b.store(), a.store(), params(h), s, ea, g), g.samples);
  // Forward: the edge moved is d away (x, 1 - x near its ends, at 90°); the back vertical
  // edges k z from their moved copies (at atan d), until the top edge is nearer.
  const double k = d / std::sqrt(1 + d * d), zs = 1 / (1 + k);
  const double forward = (d - d * d) + 2 * (k * zs * zs / 2 + (1 - zs) * (1 - zs) / 2);
  EXPECT_EQ(f.edges, 12u);
  EXPECT_EQ(f.other_edges, 12u);
  EXPECT_DOUBLE_EQ(f.length, 12);
  EXPECT_NEAR(*f.max, d, 1e-12);
  EXPECT_NEAR(*f.mean, forward / 12, 1e-6);
  // (The angle jumps at four points: the midpoint rule is within h x 90° of each.)
  EXPECT_NEAR(*f.mean_angle, (90 * 2 * d + 2 * (zs * std::atan(d) * kDeg + 90 * (1 - zs))) / 12, 4 * h * 90 / 12);
  EXPECT_EQ(f.unmatched_length, 0);
  // Backward: the moved edge d away, the moved verticals d t (at atan d), the top edges
  // lengthened by d s past the cube's corner (along their own line, the parallel one of the
  // three edges there); the rest lies on the cube's edges.
  const double lb = 10 + 2 * d + 2 * std::sqrt(1 + d * d);
  EXPECT_NEAR(g.length, lb, 1e-12);
  EXPECT_NEAR(*g.max, d, 1e-12);
  EXPECT_NEAR(*g.mean, (d + d * std::sqrt(1 + d * d) + d * d) / lb, 1e-6);
  EXPECT_NEAR(*g.mean_angle, 2 * std::sqrt(1 + d * d) * std::atan(d) * kDeg / lb, 1e-9);
}

TEST(FeatureEdges, ACubeAgainstABevelledCube) {
  Scratch s;
  const double b = 0.2, h = 0.001, c = b / std::sqrt(2.0);
  const Mesh a(s, "a.ply", ply_ascii(cube())), v(s, "b.ply", ply_ascii(bevelled_cube(b)));
  FeatureStats f, g;
  const std::vector<FeatureSegment> ea = features_of(a.store(), 30, s), eb = features_of(v.store(), 30, s);
  ASSERT_EQ(eb.size(), 15u);  // 11 of the cube's (4 shortened), the bevel's two sides and two ends
  check_rows(a.store(), v.store(), params(h), s, eb, f);
  check_rows(v.store(), a.store(), params(h), s, ea, g);
  // Forward: the bevelled edge is the bevel's offset b from the bevel's sides (parallel),
  // nearer the ends sqrt(x^2 + b^2 / 2) from its ends (at 90°); the four edges that the
  // bevel cut short are s / sqrt 2 from its ends over their last b (at 45°).
  const double forward = c * c * (std::sqrt(2.0) + std::asinh(1.0)) + b * (1 - 2 * c) + 4 * b * b / (2 * std::sqrt(2.0));
  EXPECT_NEAR(*f.max, b, 1e-12);
  EXPECT_NEAR(*f.mean, forward / 12, 1e-6);
  EXPECT_NEAR(*f.mean_angle, (90 * 2 * c + 45 * 4 * b) / 12, 1e-2);
  // Backward: the bevel's sides b from the edge (x, 1 - x at their ends, at 90°), its
  // ends min(u, b - u) from the cube's edges, at 45°.
  const double lb = 13 - 4 * b + 2 * std::sqrt(2.0) * b;
  EXPECT_NEAR(g.length, lb, 1e-12);
  EXPECT_NEAR(*g.max, b, 1e-12);
  EXPECT_NEAR(*g.mean, (2 * (b - b * b) + std::sqrt(2.0) * b * b / 2) / lb, 1e-6);
  EXPECT_NEAR(*g.mean_angle, (90 * 4 * b + 45 * 2 * std::sqrt(2.0) * b) / lb, 1e-2);
  // Within --max-distance 0.1: the bevel's sides are beyond it, their ends not.
  FeatureParams p = params(h);
  p.max_distance = 0.1;
  const FeatureStats m = feature_side(v.store(), a.store(), p, s.dir(), Control(), "test");
  EXPECT_NEAR(m.unmatched_length, 2 * (1 - 2 * 0.1), 2 * h);
  EXPECT_NEAR(m.matched_length + m.unmatched_length, lb, 1e-9);
  EXPECT_LE(*m.max, 0.1);
}

// The report's feature figures do not depend on the threads or the budget (the edges'
// sorts spill to disk under 32M, the stores are files), and a run without the option has
// none (null).
TEST(FeatureEdges, TheSameFiguresForEveryBudgetAndThreadCount) {
  if (!have_datasets()) GTEST_SKIP();
  const std::string d = datasets() + "/stanford_bunny/reconstruction/";
  const std::string args = d + "bun_zipper.ply " + d + "bun_zipper_res3.ply -s -t -q --no-bounds --json - ";
  const RunResult all = run_metro(args + "--feature-edges"),
                  small = run_metro(args + "--feature-edges --memory-limit 32M --threads 1"),
                  none = run_metro(args);
  ASSERT_EQ(all.code, 0) << all.err;
  ASSERT_EQ(small.code, 0) << small.err;
  ASSERT_EQ(none.code, 0) << none.err;
  auto features = [](const std::string& json) {
    const std::size_t at = json.find("\"feature_edges\":");
    return at == std::string::npos ? std::string() : json.substr(at, json.find("\"warnings\":") - at);
  };
  EXPECT_NE(features(all.out).find("\"mean_angle\":"), std::string::npos) << all.out;
  EXPECT_EQ(features(all.out), features(small.out));
  EXPECT_EQ(features(none.out).rfind("\"feature_edges\": null", 0), 0u) << none.out;
}

// The other mesh's edges more than the index's memory holds: the pivot's samples go to a
// file and meet the edges a part at a time, and give the same rows and figures, bit for
// bit, as the edges indexed whole.
TEST(FeatureEdges, EdgesIndexedByPartsGiveTheSameBits) {
  Scratch s;
  const Mesh a(s, "a.ply", ply_ascii(triangulated(grid(120, 120, 0, true)))),
      b(s, "b.ply", ply_ascii(triangulated(grid(150, 150, 0, true))));
  FeatureParams whole = params(0.004);
  whole.crease_angle = 0;  // every edge: 67,800 of b's
  FeatureParams parts = whole;
  parts.index_memory = 20000 * SegmentIndex::kBytesPerSegment;  // four parts
  std::vector<double> rw, rp;
  auto keep = [](std::vector<double>& v) {
    return [&v](const FeatureRows& r) {
      for (std::size_t i = 0; i < r.size(); ++i)
        v.insert(v.end(), {r.distance[i], r.angle[i], r.weight[i], double(r.position[3 * i]), double(r.position[3 * i + 2])});
    };
  };
  const FeatureStats fw = feature_side(a.store(), b.store(), whole, s.dir(), Control(), "test", keep(rw));
  const FeatureStats fp = feature_side(a.store(), b.store(), parts, s.dir(), Control(), "test", keep(rp));
  EXPECT_EQ(fw.other_edges, 67800u);
  ASSERT_GT(rw.size(), 0u);
  EXPECT_TRUE(rw == rp);
  double w[FeatureStats::kWords], p[FeatureStats::kWords];
  fw.to_words(w);
  fp.to_words(p);
  for (int k = 0; k < FeatureStats::kWords; ++k) EXPECT_EQ(w[k], p[k]) << k;
  EXPECT_GT(*fw.mean_angle, 0);
}
