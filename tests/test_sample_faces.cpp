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
  // About area / h^2 samples, each inside, sharing the face's area, raster indices unique.
  EXPECT_NEAR(double(s.size()), area(t) / (sp.h * sp.h), 0.03 * area(t) / (sp.h * sp.h));
  std::set<std::pair<int, int>> raster;
  double w = 0;
  for (const auto& x : s) {
    EXPECT_TRUE(inside(t, x.p));
    EXPECT_EQ(x.weight, s[0].weight);
    w += x.weight;
    EXPECT_TRUE(raster.insert({x.i, x.j}).second);
  }
  EXPECT_NEAR(w, area(t), 1e-12 * area(t));  // the weights add up to the area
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
      EXPECT_DOUBLE_EQ(s[0].weight, 1.0);  // max(area, h^2)
    }
  }
  EXPECT_NEAR(hits, total_area, 4 * std::sqrt(total_area));  // expected area / h^2 each
}

// A face with no lattice point but an area above h^2 (a sliver along the lattice's rows):
// always one sample, and it weighs the face's area.
TEST(SampleFaces, LongSliversAreAlwaysSampledAtTheirArea) {
  SamplingParams sp;
  sp.h = 0.1;
  for (std::uint32_t f = 0; f < 200; ++f) {
    // 10 long, 0.004 high: area 0.02 > h^2 = 0.01, and below the first row (v = h / 2).
    const Triangle t = {Vec3{0, 0, 0}, Vec3{10, 0, 0}, Vec3{5, 0.004, 0}};
    std::vector<Sample> s;
    sample_triangle(t, f, sp, s);
    ASSERT_EQ(s.size(), 1u);
    EXPECT_DOUBLE_EQ(s[0].weight, area(t));
    EXPECT_TRUE(inside(t, s[0].p));
  }
}

// Every estimate is unbiased: over many small faces of one area, the weights' total
// approaches the faces' total area, in both modes.
TEST(SampleFaces, SmallFacesAreUnbiasedInBothModes) {
  for (bool mc : {false, true}) {
    SamplingParams sp;
    sp.h = 1.0;
    sp.montecarlo = mc;
    double total_area = 0, total_weight = 0;
    for (int f = 0; f < 40000; ++f) {
      const Triangle t = {Vec3{f * 10.0 + 0.6, 0.6, 0}, Vec3{f * 10.0 + 0.9, 0.6, 0}, Vec3{f * 10.0 + 0.6, 0.9333333, 0}};
      total_area += area(t);
      std::vector<Sample> s;
      sample_triangle(t, static_cast<std::uint32_t>(f), sp, s);
      for (const auto& x : s) {
        EXPECT_DOUBLE_EQ(x.weight, 1.0);  // h^2: the face is smaller
        total_weight += x.weight;
      }
    }
    // Binomial: about 4 standard deviations.
    EXPECT_NEAR(total_weight, total_area, 4 * std::sqrt(total_area)) << (mc ? "-r" : "scan conversion");
  }
}

// -r: a face of area between h^2 and 2 h^2 draws one or two samples, each area / k.
TEST(SampleFaces, MonteCarloFacesAboveH2ShareTheirArea) {
  SamplingParams sp;
  sp.h = 0.1;
  sp.montecarlo = true;
  const Triangle t = {Vec3{0, 0, 0}, Vec3{0.15, 0, 0}, Vec3{0, 0.2, 0}};  // area 0.015
  for (std::uint32_t f = 0; f < 200; ++f) {
    std::vector<Sample> s;
    sample_triangle(t, f, sp, s);
    ASSERT_TRUE(s.size() == 1 || s.size() == 2);
    for (const auto& x : s) EXPECT_DOUBLE_EQ(x.weight, area(t) / double(s.size()));
  }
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
