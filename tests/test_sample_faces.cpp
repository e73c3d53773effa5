#include <gtest/gtest.h>

#include <set>

#include "metro/sampling/sample_faces.h"

using namespace metro;

namespace {

double area(const Triangle& t) { return 0.5 * norm(cross(t[1] - t[0], t[2] - t[0])); }

bool inside(const Triangle& t, const Vec3& p) {
  // Barycentric test in the triangle's plane, with a little tolerance.
  Vec3 n = cross(t[1] - t[0], t[2] - t[0]);
  for (int k = 0; k < 3; ++k)
    if (dot(cross(t[(k + 1) % 3] - t[k], p - t[k]), n) < -1e-12 * norm2(n)) return false;
  return std::fabs(dot(p - t[0], n)) <= 1e-12 * norm(n) * (1 + norm(p));
}

TEST(SampleFaces, ScanConversionCoversTheFaceAtSpacingH) {
  const Triangle t = {Vec3{0, 0, 0}, Vec3{1, 0.1, 0.2}, Vec3{0.3, 0.8, -0.1}};
  SamplingParams sp;
  sp.h = 0.01;
  std::vector<Sample> s;
  sample_triangle(t, 5, sp, s);
  // About area / h^2 samples, each inside, each of weight h^2, raster indices unique.
  EXPECT_NEAR(double(s.size()), area(t) / (sp.h * sp.h), 0.03 * area(t) / (sp.h * sp.h));
  std::set<std::pair<int, int>> raster;
  for (const auto& x : s) {
    EXPECT_TRUE(inside(t, x.p));
    EXPECT_DOUBLE_EQ(x.weight, sp.h * sp.h);
    EXPECT_TRUE(raster.insert({x.i, x.j}).second);
  }
  EXPECT_LE(s.size(), max_samples(t, sp));
  // The lattice is in the face's plane, aligned with its longest edge, spacing h.
  FaceFrame f = face_frame(t);
  EXPECT_TRUE(f.valid);
  for (const auto& x : s) {
    double u = dot(x.p - f.o, f.U) / sp.h - 0.5, v = dot(x.p - f.o, f.V) / sp.h - 0.5;
    EXPECT_NEAR(u, x.i, 1e-9);
    EXPECT_NEAR(v, x.j, 1e-9);
  }
}

TEST(SampleFaces, SmallFacesGetOneSampleWithProbabilityAreaOverH2) {
  SamplingParams sp;
  sp.h = 1.0;
  int hits = 0;
  const int n = 20000;
  double total_area = 0;
  for (int f = 0; f < n; ++f) {
    // Tiny triangles (area 0.05), no lattice point inside.
    Triangle t = {Vec3{f * 10.0 + 0.6, 0.6, 0}, Vec3{f * 10.0 + 0.9, 0.6, 0}, Vec3{f * 10.0 + 0.6, 0.9333333, 0}};
    total_area += area(t);
    std::vector<Sample> s;
    sample_triangle(t, static_cast<std::uint32_t>(f), sp, s);
    ASSERT_LE(s.size(), 1u);
    if (!s.empty()) {
      ++hits;
      EXPECT_TRUE(inside(t, s[0].p));
      EXPECT_DOUBLE_EQ(s[0].weight, 1.0);
    }
  }
  EXPECT_NEAR(hits, total_area, 4 * std::sqrt(total_area));  // expected area / h^2 each
}

TEST(SampleFaces, MonteCarloCountsAndWeights) {
  const Triangle t = {Vec3{0, 0, 0}, Vec3{1, 0, 0}, Vec3{0, 1, 0}};
  SamplingParams sp;
  sp.h = 0.03;
  sp.montecarlo = true;
  std::vector<Sample> s;
  sample_triangle(t, 1, sp, s);
  const double k = 0.5 / (sp.h * sp.h);
  EXPECT_TRUE(s.size() == std::size_t(std::floor(k)) || s.size() == std::size_t(std::ceil(k)));
  double w = 0;
  for (const auto& x : s) {
    EXPECT_TRUE(inside(t, x.p));
    w += x.weight;
    EXPECT_EQ(x.i, -1);
  }
  EXPECT_NEAR(w, 0.5, 1e-12);  // the weights add up to the area
}

TEST(SampleFaces, DeterministicPerFaceAndSeed) {
  const Triangle t = {Vec3{0, 0, 0}, Vec3{0.02, 0, 0}, Vec3{0, 0.02, 0}};
  SamplingParams a, b;
  a.h = b.h = 0.1;
  a.montecarlo = b.montecarlo = true;
  std::vector<Sample> s1, s2, s3;
  for (std::uint32_t f = 0; f < 500; ++f) sample_triangle(t, f, a, s1);
  for (std::uint32_t f = 0; f < 500; ++f) sample_triangle(t, f, b, s2);
  ASSERT_EQ(s1.size(), s2.size());
  for (std::size_t i = 0; i < s1.size(); ++i) EXPECT_EQ(s1[i].p, s2[i].p);
  b.rng = CounterRng(99, RngStream::sample_forward);
  for (std::uint32_t f = 0; f < 500; ++f) sample_triangle(t, f, b, s3);
  EXPECT_FALSE(s1.size() == s3.size() && std::equal(s1.begin(), s1.end(), s3.begin(), [](auto& x, auto& y) { return x.p == y.p; }));
}

TEST(SampleFaces, DegenerateFacesGiveNothing) {
  SamplingParams sp;
  sp.h = 0.01;
  std::vector<Sample> s;
  sample_triangle({Vec3{0, 0, 0}, Vec3{1, 0, 0}, Vec3{2, 0, 0}}, 0, sp, s);
  sample_triangle({Vec3{1, 1, 1}, Vec3{1, 1, 1}, Vec3{1, 1, 1}}, 1, sp, s);
  EXPECT_TRUE(s.empty());
}

}  // namespace
