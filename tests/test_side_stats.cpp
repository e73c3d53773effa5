// accumulate/side_stats.cpp: a side's accumulator — per-sample and per-face additions give
// the same figures, in any order and merge.

#include <gtest/gtest.h>

#include <random>

#include "metro/accumulate/side_stats.h"

using namespace metro;

namespace {

TEST(SideStats, AddFaceGivesTheFiguresOfAddPerSample) {
  std::mt19937_64 rng(5);
  std::normal_distribution<double> e(0.0, 1e-3);
  std::uniform_real_distribution<double> w(1e-8, 1e-5);
  for (double uniform : {0.0, 4e-6}) {
    SideAccumulator one, face;
    one.set_uniform_weight(uniform);
    face.set_uniform_weight(uniform);
    for (int f = 0; f < 3000; ++f) {
      const std::size_t n = 1 + rng() % 40;
      const double wf = f % 7 == 0 ? uniform : w(rng);  // some faces of the uniform weight
      std::vector<double> errors(n);
      for (auto& x : errors) x = rng() % 11 == 0 ? 0.0 : e(rng);
      for (double x : errors) one.add(x, wf);
      face.add_face(errors.data(), n, wf);
    }
    EXPECT_EQ(one.stats().to_json(), face.stats().to_json());
    EXPECT_EQ(one.samples(), face.samples());
  }
}

TEST(SideStats, FiguresFollowTheirDefinitions) {
  SideAccumulator a;
  const double e[] = {0.5, -0.25, 0.0, 1.0};
  a.add_face(e, 2, 2.0);      // +0.5 and -0.25, weight 2
  a.add_face(e + 2, 2, 1.0);  // 0 and +1, weight 1
  const SideStats s = a.stats();
  EXPECT_EQ(s.samples, 4u);
  EXPECT_EQ(s.samples_positive, 2u);
  EXPECT_EQ(s.samples_negative, 1u);
  EXPECT_DOUBLE_EQ(s.area_sampled, 6.0);
  EXPECT_DOUBLE_EQ(s.max, 1.0);
  EXPECT_DOUBLE_EQ(s.max_positive, 1.0);
  EXPECT_DOUBLE_EQ(s.max_negative, 0.25);
  EXPECT_DOUBLE_EQ(s.mean, (0.5 * 2 + 0.25 * 2 + 1.0) / 6.0);
  EXPECT_DOUBLE_EQ(s.mean_positive, (0.5 * 2 + 1.0) / 3.0);
  EXPECT_DOUBLE_EQ(s.volume_positive, 2.0);
  EXPECT_DOUBLE_EQ(s.volume_negative, 0.5);
  EXPECT_DOUBLE_EQ(s.volume_total, 2.5);
  EXPECT_DOUBLE_EQ(s.rms, std::sqrt((0.25 * 2 + 0.0625 * 2 + 1.0) / 6.0));
}

TEST(SideStats, MergeAndStateRoundTrip) {
  SideAccumulator a, b, all;
  const double e1[] = {0.1, -0.2, 0.3}, e2[] = {-0.4, 0.5};
  a.add_face(e1, 3, 0.5);
  b.add_face(e2, 2, 0.25);
  all.add_face(e1, 3, 0.5);
  all.add_face(e2, 2, 0.25);
  SideAccumulator m = a;
  m.merge(b);
  EXPECT_EQ(m.stats().to_json(), all.stats().to_json());
  EXPECT_EQ(SideAccumulator::from_state(m.state()).stats().to_json(), m.stats().to_json());
}

}  // namespace
