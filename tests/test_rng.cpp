#include <gtest/gtest.h>

#include "metro/core/rng.h"

using namespace metro;

namespace {

// Known-answer tests of Random123's kat_vectors for philox4x32-10.
TEST(Rng, Philox4x32KnownAnswers) {
  auto r = philox4x32({0, 0, 0, 0}, {0, 0});
  EXPECT_EQ(r, (std::array<std::uint32_t, 4>{0x6627e8d5u, 0xe169c58du, 0xbc57ac4cu, 0x9b00dbd8u}));
  r = philox4x32({0xffffffffu, 0xffffffffu, 0xffffffffu, 0xffffffffu}, {0xffffffffu, 0xffffffffu});
  EXPECT_EQ(r, (std::array<std::uint32_t, 4>{0x408f276du, 0x41c83b0eu, 0xa20bc7c6u, 0x6d5451fdu}));
  r = philox4x32({0x243f6a88u, 0x85a308d3u, 0x13198a2eu, 0x03707344u}, {0xa4093822u, 0x299f31d0u});
  EXPECT_EQ(r, (std::array<std::uint32_t, 4>{0xd16cfe09u, 0x94fdccebu, 0x5001e420u, 0x24126ea1u}));
}

TEST(Rng, PureFunctionOfSeedStreamFaceDraw) {
  CounterRng a(7, RngStream::sample_forward), b(7, RngStream::sample_forward);
  CounterRng c(8, RngStream::sample_forward), d(7, RngStream::sample_backward);
  EXPECT_EQ(a.bits(123, 4), b.bits(123, 4));
  EXPECT_NE(a.bits(123, 4), c.bits(123, 4));
  EXPECT_NE(a.bits(123, 4), d.bits(123, 4));
  EXPECT_NE(a.bits(123, 4), a.bits(124, 4));
  EXPECT_NE(a.bits(123, 4), a.bits(123, 5));
  double mean = 0;
  for (int i = 0; i < 100000; ++i) {
    double x = a.uniform(static_cast<std::uint64_t>(i), 0);
    ASSERT_GE(x, 0.0);
    ASSERT_LT(x, 1.0);
    mean += x;
  }
  EXPECT_NEAR(mean / 100000, 0.5, 0.005);
}

}  // namespace
