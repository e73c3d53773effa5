#include <gtest/gtest.h>

#include <random>

#include "metro/index/point_triangle.h"

using namespace metro;

namespace {

// Brute force: the minimum over a dense barycentric lattice and the exact edge points.
double brute_distance2(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  double best = 1e300;
  const int n = 200;
  for (int i = 0; i <= n; ++i)
    for (int j = 0; i + j <= n; ++j) {
      double u = double(i) / n, v = double(j) / n;
      Vec3 q = a + (b - a) * u + (c - a) * v;
      best = std::min(best, norm2(p - q));
    }
  return best;
}

TEST(PointTriangle, Regions) {
  const Vec3 a{0, 0, 0}, b{1, 0, 0}, c{0, 1, 0};
  auto cp = closest_point_on_triangle({0.2, 0.2, 1}, a, b, c);
  EXPECT_EQ(cp.feature, Feature::face);
  EXPECT_DOUBLE_EQ(cp.distance2, 1.0);
  cp = closest_point_on_triangle({-1, -1, 0}, a, b, c);
  EXPECT_EQ(cp.feature, Feature::vertex0);
  EXPECT_DOUBLE_EQ(cp.distance2, 2.0);
  cp = closest_point_on_triangle({2, -1, 0}, a, b, c);
  EXPECT_EQ(cp.feature, Feature::vertex1);
  cp = closest_point_on_triangle({0.5, -2, 0}, a, b, c);
  EXPECT_EQ(cp.feature, Feature::edge01);
  EXPECT_DOUBLE_EQ(cp.distance2, 4.0);
  cp = closest_point_on_triangle({1, 1, 0}, a, b, c);
  EXPECT_EQ(cp.feature, Feature::edge12);
  EXPECT_DOUBLE_EQ(cp.distance2, 0.5);
  cp = closest_point_on_triangle({-3, 0.5, 0}, a, b, c);
  EXPECT_EQ(cp.feature, Feature::edge20);
  EXPECT_DOUBLE_EQ(cp.distance2, 9.0);
  cp = closest_point_on_triangle({-1, 3, 0}, a, b, c);
  EXPECT_EQ(cp.feature, Feature::vertex2);
}

TEST(PointTriangle, MatchesBruteForceOnRandomTriangles) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int t = 0; t < 300; ++t) {
    Vec3 a{u(rng), u(rng), u(rng)}, b{u(rng), u(rng), u(rng)}, c{u(rng), u(rng), u(rng)};
    if (t % 10 == 0) c = a + (b - a) * 0.3 + Vec3{0, 0, 1e-9};  // slivers
    Vec3 p{2 * u(rng), 2 * u(rng), 2 * u(rng)};
    double exact = closest_point_on_triangle(p, a, b, c).distance2;
    double prepared = closest_point(p, prepare_triangle(a, b, c)).distance2;
    double brute = brute_distance2(p, a, b, c);
    // The lattice can only over-estimate; it is within its spacing of the truth.
    EXPECT_LE(exact, brute * (1 + 1e-12) + 1e-15);
    EXPECT_NEAR(std::sqrt(exact), std::sqrt(brute), 0.02);
    EXPECT_NEAR(prepared, exact, 1e-12 * (1 + exact));
  }
}

// The prepared test (projection, then the edges whose barycentric is negative) against
// Ericson's region test, on points all around triangles of every shape.
TEST(PointTriangle, PreparedMatchesRegionTest) {
  std::mt19937_64 rng(12);
  std::uniform_real_distribution<double> u(-1, 1);
  int outside = 0, inside = 0;
  for (int t = 0; t < 2000; ++t) {
    Vec3 a{u(rng), u(rng), u(rng)}, b{u(rng), u(rng), u(rng)}, c{u(rng), u(rng), u(rng)};
    if (t % 7 == 0) c = a + (b - a) * 0.5 + cross(b - a, c - a) * 1e-3;  // thin
    const PreparedTriangle pt = prepare_triangle(a, b, c);
    for (int k = 0; k < 100; ++k) {
      Vec3 p{2 * u(rng), 2 * u(rng), 2 * u(rng)};
      if (k % 3 == 0) p = a + (b - a) * (1.5 * u(rng)) + (c - a) * (1.5 * u(rng));  // near the plane
      const ClosestPoint e = closest_point_on_triangle(p, a, b, c), f = closest_point(p, pt);
      ASSERT_NEAR(f.distance2, e.distance2, 1e-12 * (1 + e.distance2));
      // The point itself is ill-conditioned along a thin triangle; the distance is not.
      ASSERT_LE(norm(f.point - e.point), 1e-6) << t << " " << k;
      ASSERT_NEAR(norm2(p - f.point), f.distance2, 1e-12 * (1 + f.distance2));
      if (norm(f.point - e.point) < 1e-12 && e.feature != f.feature) {
        // Two names for one point: a vertex and an edge ending there (t rounded to 0 or 1).
        const bool vertex_e = e.feature >= Feature::vertex0 && e.feature <= Feature::vertex2;
        const bool vertex_f = f.feature >= Feature::vertex0 && f.feature <= Feature::vertex2;
        EXPECT_TRUE(vertex_e || vertex_f) << t << " " << k;
      }
      (e.feature == Feature::face ? inside : outside)++;
    }
  }
  EXPECT_GT(inside, 5000);
  EXPECT_GT(outside, 10000);
}

TEST(PointTriangle, DegenerateTriangles) {
  const Vec3 p{0.5, 1, 0};
  // Collinear corners: the segment from (0,0,0) to (2,0,0).
  auto cp = closest_point_on_triangle(p, {0, 0, 0}, {1, 0, 0}, {2, 0, 0});
  EXPECT_DOUBLE_EQ(cp.distance2, 1.0);
  cp = closest_point_on_triangle({3, 0, 0}, {0, 0, 0}, {2, 0, 0}, {1, 0, 0});
  EXPECT_DOUBLE_EQ(cp.distance2, 1.0);
  // Two coincident corners and a point.
  cp = closest_point_on_triangle({0, 0, 2}, {0, 0, 0}, {0, 0, 0}, {0, 0, 0});
  EXPECT_DOUBLE_EQ(cp.distance2, 4.0);
  cp = closest_point(p, prepare_triangle({0, 0, 0}, {1, 0, 0}, {1, 0, 0}));
  EXPECT_DOUBLE_EQ(cp.distance2, 1.0);
  EXPECT_TRUE(std::isfinite(cp.point.x));
}

TEST(PointTriangle, PointsOnTheTriangleAreAtZero) {
  const Vec3 a{0.1, 0.2, 0.3}, b{1.5, 0.1, -0.2}, c{0.3, 1.7, 0.9};
  EXPECT_EQ(closest_point_on_triangle(a, a, b, c).distance2, 0.0);
  EXPECT_EQ(closest_point_on_triangle(c, a, b, c).distance2, 0.0);
  Vec3 m = (a + b + c) / 3.0;
  EXPECT_LT(closest_point_on_triangle(m, a, b, c).distance2, 1e-30);
}

}  // namespace
