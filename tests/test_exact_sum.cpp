#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "metro/accumulate/exact_sum.h"

namespace {

// Reference: Shewchuk's exact expansion summation with the final correct rounding, as in
// CPython's math.fsum (msum). Independent of ExactSum's fixed-point design.
double fsum(const std::vector<double>& xs) {
  std::vector<double> partials;
  for (double x : xs) {
    std::size_t i = 0;
    for (double y : partials) {
      if (std::fabs(x) < std::fabs(y)) std::swap(x, y);
      double hi = x + y;
      double lo = y - (hi - x);
      if (lo != 0.0) partials[i++] = lo;
      x = hi;
    }
    partials.resize(i);
    partials.push_back(x);
  }
  if (partials.empty()) return 0.0;
  std::size_t n = partials.size();
  double hi = partials[--n], lo = 0;
  while (n > 0) {
    double x = hi, y = partials[--n];
    hi = x + y;
    double yr = hi - x;
    lo = y - yr;
    if (lo != 0.0) break;
  }
  // Half-way cases: make the rounding correct (CPython's correction).
  if (n > 0 && ((lo < 0.0 && partials[n - 1] < 0.0) || (lo > 0.0 && partials[n - 1] > 0.0))) {
    double y = lo * 2.0;
    double x = hi + y;
    double yr = x - hi;
    if (y == yr) hi = x;
  }
  return hi;
}

double exact(const std::vector<double>& xs) {
  metro::ExactSum s;
  for (double x : xs) s.add(x);
  return s.value();
}

TEST(ExactSum, CancellationLeavesTheSmallTerm) {
  std::vector<double> xs = {1e100, 1.0, -1e100, 1e-300, -1e-300, 3.0};
  EXPECT_EQ(exact(xs), 4.0);
  EXPECT_EQ(exact({0.1, 0.2, 0.3, -0.6}), fsum({0.1, 0.2, 0.3, -0.6}));
  EXPECT_EQ(exact({}), 0.0);
  EXPECT_EQ(exact({-0.0}), 0.0);
}

TEST(ExactSum, ExtremesAndSubnormals) {
  const double tiny = std::numeric_limits<double>::denorm_min();
  const double big = std::numeric_limits<double>::max();
  EXPECT_EQ(exact({tiny, tiny, tiny}), 3 * tiny);
  EXPECT_EQ(exact({big, -big, tiny}), tiny);
  EXPECT_EQ(exact({big, big}), INFINITY);  // overflows as IEEE addition does
  EXPECT_EQ(exact({-big, -big}), -INFINITY);
  EXPECT_EQ(exact({big, big, -big}), big);  // but an exact intermediate does not
  EXPECT_TRUE(std::isnan(exact({INFINITY, -INFINITY})));
  EXPECT_EQ(exact({INFINITY, 1.0}), INFINITY);
  EXPECT_EQ(exact({std::ldexp(1.0, -1022), -tiny}), std::ldexp(1.0, -1022) - tiny);
}

TEST(ExactSum, RoundsHalfToEven) {
  // 2^53 + 1 is a tie between 2^53 and 2^53 + 2: even wins; a sticky bit breaks it.
  const double p53 = std::ldexp(1.0, 53);
  EXPECT_EQ(exact({p53, 1.0}), p53);
  EXPECT_EQ(exact({p53, 1.0, std::ldexp(1.0, -60)}), p53 + 2);
  EXPECT_EQ(exact({p53 + 2, 1.0}), p53 + 4);
  EXPECT_EQ(exact({-p53, -1.0}), -p53);
}

TEST(ExactSum, MatchesCorrectlyRoundedReferenceOnRandomData) {
  std::mt19937_64 rng(12345);
  std::uniform_real_distribution<double> mant(-1.0, 1.0);
  std::uniform_int_distribution<int> expo(-80, 80);
  for (int trial = 0; trial < 300; ++trial) {
    std::vector<double> xs;
    int n = 1 + trial * 7;
    for (int i = 0; i < n; ++i) xs.push_back(std::ldexp(mant(rng), expo(rng)));
    if (trial % 3 == 0) {  // heavy cancellation
      std::vector<double> neg = xs;
      for (double& x : neg) x = -x;
      xs.insert(xs.end(), neg.begin(), neg.end());
      xs.push_back(std::ldexp(mant(rng), -500));
    }
    ASSERT_EQ(exact(xs), fsum(xs)) << "trial " << trial;
  }
}

TEST(ExactSum, SameBitsForAnyOrderAndAnySplit) {
  std::mt19937_64 rng(99);
  std::uniform_real_distribution<double> u(0.0, 1e-3);
  std::vector<double> xs(100000);
  for (double& x : xs) x = u(rng) * u(rng);
  const double ref = exact(xs);
  for (int t = 0; t < 5; ++t) {
    std::shuffle(xs.begin(), xs.end(), rng);
    // Split into uneven parts, sum each, merge in a random order.
    std::vector<metro::ExactSum> parts(7);
    for (std::size_t i = 0; i < xs.size(); ++i) parts[(i * 31 + t) % 7 + 0].add(xs[i]);
    std::shuffle(parts.begin(), parts.end(), rng);
    metro::ExactSum total;
    for (auto& p : parts) total += p;
    ASSERT_EQ(total.value(), ref);
  }
  // A naive double sum of the same data generally differs in the last bits.
  double naive = 0;
  for (double x : xs) naive += x;
  EXPECT_NEAR(naive, ref, 1e-9 * ref);
}

TEST(ExactSum, StateRoundTrips) {
  metro::ExactSum s;
  for (int i = 0; i < 1000; ++i) s.add(std::ldexp(1.0 + i, -i % 200) * (i % 2 ? -1 : 1));
  auto st = s.state();
  metro::ExactSum r = metro::ExactSum::from_state(st);
  EXPECT_EQ(r.value(), s.value());
  EXPECT_TRUE(r == s);
  r.add(1.0);
  EXPECT_FALSE(r == s);
}

TEST(ExactSum, ManyAdditionsCarryCorrectly) {
  // More additions than a chunk can take without carrying, of the same value.
  metro::ExactSum s;
  const double x = 0.7;
  const std::uint64_t n = (std::uint64_t(1) << 30) + 12345;
  for (std::uint64_t i = 0; i < n; ++i) s.add(x);
  // n x exactly: x 2^30 is exact, and x 12345 = p + e exactly (an error-free product).
  const double p = x * 12345.0, e = std::fma(x, 12345.0, -p);
  EXPECT_EQ(s.value(), fsum({x * 1073741824.0, p, e}));
}

}  // namespace

// add_nonnegative is add's fast path for positive normal numbers: the same state for every
// kind of input, positive normals of all exponents, and the others it passes on to add().
TEST(ExactSum, AddNonnegativeEqualsAdd) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> mant(1.0, 2.0);
  std::uniform_int_distribution<int> expo(-1074, 1023);
  std::vector<double> xs = {0.0, -0.0, 5e-324, 1e-310, -1e-310, -3.5, 1e308, 1.7976931348623157e308,
                            2.2250738585072014e-308};
  for (int i = 0; i < 100000; ++i) xs.push_back(std::ldexp(mant(rng), expo(rng)) * (i % 17 == 0 ? -1 : 1));
  metro::ExactSum a, b;
  for (double x : xs) {
    a.add(x);
    b.add_nonnegative(x);
  }
  EXPECT_TRUE(a == b);
  EXPECT_EQ(a.value(), b.value());
  metro::ExactSum n;
  n.add_nonnegative(std::nan(""));
  EXPECT_TRUE(std::isnan(n.value()));
  metro::ExactSum inf;
  inf.add_nonnegative(INFINITY);
  EXPECT_EQ(inf.value(), INFINITY);
}
