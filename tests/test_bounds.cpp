// The certified upper bound (SPEC.md, "Bounds"): the point-triangle bound against a long
// double reference; a plane against a dented reference, whose supremum lies inside a face
// away from every vertex and sample, bounded within the tolerance of its analytic value;
// random small meshes, where no face's bound and no side's is ever below a dense brute
// force.

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "helpers.h"
#include "metro/index/certified_distance.h"
#include "metro/pipeline/run_compare.h"
#include "metro/run/run_file.h"

using namespace metro;
using namespace metro::test;

namespace {

using LD = long double;
struct V {
  LD x, y, z;
};
V operator-(V a, V b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
V operator+(V a, V b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
V operator*(V a, LD s) { return {a.x * s, a.y * s, a.z * s}; }
LD dotl(V a, V b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
V vl(const Vec3& p) { return {p.x, p.y, p.z}; }

LD segment_distance(V p, V a, V b) {
  const V ab = b - a;
  const LD l2 = dotl(ab, ab);
  LD t = l2 > 0 ? dotl(p - a, ab) / l2 : 0;
  t = t < 0 ? 0 : (t > 1 ? 1 : t);
  const V d = p - (a + ab * t);
  return std::sqrt(dotl(d, d));
}

// The distance from p to triangle (a, b, c) in long double: the face if the projection is
// inside, else the nearest edge.
LD distance_ld(const Vec3& pp, const Vec3& aa, const Vec3& bb, const Vec3& cc) {
  const V p = vl(pp), a = vl(aa), b = vl(bb), c = vl(cc);
  const V ab = b - a, ac = c - a, ap = p - a;
  const LD d00 = dotl(ab, ab), d01 = dotl(ab, ac), d11 = dotl(ac, ac), d20 = dotl(ap, ab), d21 = dotl(ap, ac);
  const LD det = d00 * d11 - d01 * d01;
  LD best = std::min({segment_distance(p, a, b), segment_distance(p, b, c), segment_distance(p, c, a)});
  if (det > 1e-30L * d00 * d11) {
    const LD v = (d11 * d20 - d01 * d21) / det, w = (d00 * d21 - d01 * d20) / det;
    if (v >= 0 && w >= 0 && v + w <= 1) {
      const V d = p - (a + ab * v + ac * w);
      best = std::min(best, std::sqrt(dotl(d, d)));
    }
  }
  return best;
}

TEST(Bounds, PointTriangleBoundIsCertifiedAndTight) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  int slivers = 0;
  for (int i = 0; i < 200000; ++i) {
    const double scale = std::pow(10.0, static_cast<int>(rng() % 7) - 3);
    const Vec3 off{u(rng) * 100, u(rng) * 100, u(rng) * 100};  // coordinates far from the origin too
    Vec3 a = off + Vec3{u(rng), u(rng), u(rng)} * scale, b = off + Vec3{u(rng), u(rng), u(rng)} * scale;
    Vec3 c = off + Vec3{u(rng), u(rng), u(rng)} * scale;
    if (i % 5 == 0) {  // a sliver: c almost on the line ab
      const double t = u(rng);
      c = a + (b - a) * t + Vec3{u(rng), u(rng), u(rng)} * (scale * 1e-9);
      ++slivers;
    }
    if (i % 97 == 0) c = b;  // degenerate
    const Vec3 p = off + Vec3{u(rng), u(rng), u(rng)} * (scale * (i % 3 == 0 ? 0.01 : 2.0));
    const CertifiedTriangle g = certify(prepare_triangle(a, b, c));
    const double up = distance_upper(p, g);
    const LD truth = distance_ld(p, a, b, c);
    ASSERT_GE(static_cast<LD>(up), truth) << i;
    // Tight: a few ulps of the distance and ~1e-15 of the coordinates' magnitude.
    EXPECT_LE(static_cast<LD>(up) - truth, 1e-14L * truth + 2.02L * g.point_error + 1e-15L) << i;
  }
  EXPECT_GT(slivers, 0);
}

// The pivot: the unit square z = 0 as a 3 x 3 grid; the reference: a square pyramid dent of
// depth D under it, apex below the centre. The distance to the reference is the smallest of
// four affine functions on the square (the faces' planes), largest at the centre:
// D w / sqrt(w^2 + D^2), w = 1/2. The centre lies on an edge of the grid, away from its
// vertices, and no lattice point is on it.
TEST(Bounds, SupremumInsideAFaceIsBoundedWithinTheTolerance) {
  Scratch s;
  const double D = 0.1, w = 0.5;
  PolyMesh dent;
  dent.vertices = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0.5, 0.5, -D}};
  dent.faces = {{0, 1, 4}, {1, 2, 4}, {2, 3, 4}, {3, 0, 4}};
  const std::string a = s.write("plane.ply", ply_ascii(grid(3, 3))), b = s.write("dent.ply", ply_ascii(dent));
  const double analytic = D * w / std::sqrt(w * w + D * D);
  for (const char* step : {"5", "1"}) {
    CompareOptions o;
    o.mesh_a = a;
    o.mesh_b = b;
    o.step = std::atof(step);
    o.text_only = true;
    const CompareResult r = run_compare(o);
    const double tol = o.bound_tolerance / 100 * r.a.bbox_diagonal;
    ASSERT_TRUE(r.forward.stats.upper);
    const double up = *r.forward.stats.upper, mx = r.forward.stats.max;
    EXPECT_GE(up, analytic) << step;
    EXPECT_LE(up - analytic, tol) << step;
    EXPECT_LE(mx, analytic * (1 + 1e-12)) << step;
    EXPECT_LE(up - mx, tol) << step;
    // The samples and vertices alone stay farther below: the subdivision found the point.
    ASSERT_TRUE(r.forward.vertices);
    EXPECT_LT(std::max({r.forward.vertices->max[0], r.forward.vertices->max[1], r.forward.vertices->max[2]}),
              analytic - 10 * tol);
    ASSERT_TRUE(r.forward.bounds);
    EXPECT_GT(r.forward.bounds->refined, 0u);
    EXPECT_EQ(r.forward.bounds->unfinished, 0u);
  }
}

// A random height field over the unit square.
PolyMesh random_field(int n, double amplitude, double offset, std::mt19937_64& rng) {
  PolyMesh m = triangulated(grid(n, n));
  std::uniform_real_distribution<double> u(-amplitude, amplitude);
  for (Vec3& v : m.vertices) v.z = offset + u(rng);
  return m;
}

double brute_distance(const Vec3& p, const PolyMesh& ref) {
  double best = INFINITY;
  for (const auto& f : ref.faces)
    best = std::min(best, std::sqrt(point_triangle_distance2(p, ref.vertices[f[0]], ref.vertices[f[1]], ref.vertices[f[2]])));
  return best;
}

// The largest distance over a dense barycentric grid of a triangle (corners included).
double brute_face_max(const Vec3& a, const Vec3& b, const Vec3& c, const PolyMesh& ref, int n) {
  double m = 0;
  for (int i = 0; i <= n; ++i)
    for (int j = 0; i + j <= n; ++j) {
      const double s = double(i) / n, t = double(j) / n;
      m = std::max(m, brute_distance(a + (b - a) * s + (c - a) * t, ref));
    }
  return m;
}

TEST(Bounds, NeverBelowADenseBruteForceOnRandomMeshes) {
  Scratch s;
  std::mt19937_64 rng(2026);
  int cases = 0;
  for (int k = 0; k < 6; ++k) {
    const PolyMesh pivot = random_field(3 + k % 3, 0.08, 0.0, rng);
    const PolyMesh ref = random_field(4 + (k * 7) % 5, 0.08, 0.03 * (k % 2), rng);
    const std::string a = s.write("a" + std::to_string(k) + ".ply", ply_ascii(pivot));
    const std::string b = s.write("b" + std::to_string(k) + ".ply", ply_ascii(ref));
    // A loose tolerance leaves looser bounds to catch; -r and the reference's sign change
    // which points are evaluated.
    for (const char* tolerance : {"0.01", "2"}) {
      CompareOptions o;
      o.mesh_a = a;
      o.mesh_b = b;
      o.step = 4;
      o.montecarlo = k % 3 == 2;
      o.sign_from = k % 2 ? SignFrom::reference : SignFrom::pivot;
      o.bound_tolerance = std::atof(tolerance);
      o.text_only = true;
      o.output = s.path("r" + std::to_string(k) + tolerance + ".h5");
      const CompareResult r = run_compare(o);
      auto run = RunFile::open_read(o.output);
      std::vector<double> upper, sum, weight, mx;
      std::vector<std::uint32_t> count;
      ASSERT_TRUE(run->read_face_upper(Side::forward, 0, pivot.faces.size(), upper));
      run->read_faces(Side::forward, 0, pivot.faces.size(), sum, weight, mx, count);
      double side_brute = 0;
      for (std::size_t f = 0; f < pivot.faces.size(); ++f) {
        const auto& F = pivot.faces[f];
        const double brute = brute_face_max(pivot.vertices[F[0]], pivot.vertices[F[1]], pivot.vertices[F[2]], ref, 48);
        side_brute = std::max(side_brute, brute);
        EXPECT_GE(upper[f], brute) << "case " << k << " face " << f;
        EXPECT_GE(upper[f], mx[f]) << "case " << k << " face " << f;
      }
      ASSERT_TRUE(r.forward.stats.upper);
      EXPECT_GE(*r.forward.stats.upper, side_brute) << "case " << k;
      EXPECT_LE(r.forward.stats.max, *r.forward.stats.upper) << "case " << k;
      EXPECT_LE(*r.forward.stats.upper - r.forward.stats.max, o.bound_tolerance / 100 * r.a.bbox_diagonal) << "case " << k;
      ++cases;
    }
  }
  EXPECT_EQ(cases, 12);
}

TEST(Bounds, NoBoundsGivesNullAndNoDataset) {
  Scratch s;
  const std::string a = s.write("a.ply", ply_ascii(grid(2, 2))), b = s.write("b.ply", ply_ascii(grid(3, 3, 0.1)));
  RunResult r = run_metro(a + " " + b + " -q --no-bounds --json - -o " + s.path("r.h5"));
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("\"upper\":null"), std::string::npos) << r.out;
  auto run = RunFile::open_read(s.path("r.h5"));
  std::vector<double> upper;
  EXPECT_FALSE(run->read_face_upper(Side::forward, 0, 8, upper));
  RunResult q = run_metro("query " + s.path("r.h5") + " above 0.01 --possible");
  EXPECT_EQ(q.code, 1) << q.err;  // a usage error: the run has no bounds
  EXPECT_NE(q.err.find("--no-bounds"), std::string::npos) << q.err;
  r = run_metro(a + " " + b + " -q --json - -s");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("\"hausdorff_upper\": 0.1"), std::string::npos) << r.out;  // two parallel planes 0.1 apart
}

}  // namespace

namespace {

// above --possible lists exactly the faces whose stored bound exceeds E, a superset of
// the faces with a sample above E; colorize --mode upper gives each vertex the largest
// bound of its faces.
TEST(Bounds, PossibleFacesAndUpperColoursFollowTheFaceBounds) {
  Scratch s;
  std::mt19937_64 rng(5);
  const PolyMesh pivot = random_field(4, 0.08, 0.0, rng), ref = random_field(6, 0.08, 0.02, rng);
  const std::string a = s.write("a.ply", ply_ascii(pivot)), b = s.write("b.ply", ply_ascii(ref));
  const std::string run = s.path("r.h5");
  ASSERT_EQ(run_metro(a + " " + b + " -q -t -l4 -o " + run).code, 0);
  auto file = RunFile::open_read(run);
  std::vector<double> upper, sum, weight, mx;
  std::vector<std::uint32_t> count;
  ASSERT_TRUE(file->read_face_upper(Side::forward, 0, pivot.faces.size(), upper));
  std::vector<double> sorted = upper;
  std::sort(sorted.begin(), sorted.end());
  const double e = sorted[sorted.size() / 2];  // half the faces above
  std::string expected;
  for (std::size_t f = 0; f < upper.size(); ++f)
    if (upper[f] > e) expected += std::to_string(f) + ",";
  const RunResult possible = run_metro("query " + run + " above " + num(e) + " --possible --json -");
  const RunResult plain = run_metro("query " + run + " above " + num(e) + " --json -");
  ASSERT_EQ(possible.code, 0) << possible.err;
  ASSERT_EQ(plain.code, 0) << plain.err;
  auto ids = [](const std::string& json) {
    const std::size_t p = json.find("\"face_ids\":[") + 12;
    std::string list = json.substr(p, json.find(']', p) - p);
    return list.empty() ? list : list + ",";
  };
  EXPECT_EQ(ids(possible.out), expected);
  std::size_t from = 0;
  const std::string pl = ids(plain.out), po = "," + ids(possible.out);
  while (from < pl.size()) {  // every face with a sample above E is a possible one
    const std::size_t c = pl.find(',', from);
    EXPECT_NE(po.find("," + pl.substr(from, c - from) + ","), std::string::npos) << pl;
    from = c + 1;
  }
  const RunResult col = run_metro("query " + run + " colorize --mode upper --out " + s.path("u.ply"));
  ASSERT_EQ(col.code, 0) << col.err;
  const PlyColumns c = read_ply_columns(s.path("u.ply"));
  ASSERT_EQ(c.vertex.count("quality"), 1u);
  const std::vector<double>& quality = c.vertex.at("quality");
  ASSERT_EQ(quality.size(), pivot.vertices.size());
  std::vector<double> want(pivot.vertices.size(), 0);
  for (std::size_t f = 0; f < pivot.faces.size(); ++f)
    for (std::uint32_t v : pivot.faces[f]) want[v] = std::max(want[v], upper[f]);
  for (std::size_t v = 0; v < want.size(); ++v) EXPECT_FLOAT_EQ(static_cast<float>(quality[v]), static_cast<float>(want[v])) << v;
  EXPECT_EQ(run_metro("query " + run + " colorize --mode upper --out " + s.path("u.obj")).code, 1);  // a PLY only
}

}  // namespace
