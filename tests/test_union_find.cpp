#include <gtest/gtest.h>

#include <random>

#include "helpers.h"
#include "metro/ingest/union_find.h"

using namespace metro;

namespace {

TEST(UnionFind, PagedAndInMemoryAgree) {
  test::Scratch s;
  const std::uint64_t n = 300000;
  // 64 KiB of cache for a 1.2 MB array: the disk path with constant page traffic.
  UnionFind mem(n, std::size_t(64) << 20, s.dir(), "a");
  UnionFind disk(n, std::size_t(256) << 10, s.dir(), "b");
  std::mt19937_64 rng(3);
  // Chains of neighbours (what a scan's faces look like) plus random long links.
  for (std::uint64_t i = 0; i + 1 < n; ++i) {
    if (i % 1000 == 999) continue;  // 300 chains
    mem.unite(i, i + 1);
    disk.unite(i, i + 1);
  }
  for (int k = 0; k < 50; ++k) {
    std::uint64_t a = rng() % n, b = rng() % n;
    mem.unite(a, b);
    disk.unite(a, b);
  }
  EXPECT_EQ(mem.count_roots(), disk.count_roots());
  EXPECT_LE(mem.count_roots(), 300u);
  EXPECT_GE(mem.count_roots(), 250u);
  for (int k = 0; k < 1000; ++k) {
    std::uint64_t a = rng() % n;
    ASSERT_EQ(mem.find(a), disk.find(a));
  }
}

TEST(ParityUnionFind, DetectsAnOddCycle) {
  test::Scratch s;
  // A consistent system: a strip where every other link says "flip".
  ParityUnionFind ok(10, 1 << 20, s.dir(), "p");
  for (int i = 0; i < 9; ++i) EXPECT_TRUE(ok.unite(i, i + 1, i % 2 == 0));
  EXPECT_TRUE(ok.unite(0, 9, true));  // parity of the path 0..9: 5 flips -> odd
  EXPECT_TRUE(ok.consistent());
  // A Moebius band: a cycle with an odd number of flips cannot be oriented.
  ParityUnionFind bad(4, 1 << 20, s.dir(), "q");
  bad.unite(0, 1, false);
  bad.unite(1, 2, false);
  bad.unite(2, 3, false);
  EXPECT_FALSE(bad.unite(3, 0, true));
  EXPECT_FALSE(bad.consistent());
}

TEST(ParityUnionFind, PagedMatchesInMemory) {
  test::Scratch s;
  const std::uint64_t n = 200000;
  ParityUnionFind mem(n, std::size_t(64) << 20, s.dir(), "a");
  ParityUnionFind disk(n, std::size_t(256) << 10, s.dir(), "b");
  std::mt19937_64 rng(5);
  for (std::uint64_t i = 0; i + 1 < n; ++i) {
    bool odd = rng() & 1;
    ASSERT_EQ(mem.unite(i, i + 1, odd), disk.unite(i, i + 1, odd));
  }
  for (int k = 0; k < 100; ++k) {
    std::uint64_t a = rng() % n, b = rng() % n;
    bool odd = rng() & 1;
    ASSERT_EQ(mem.unite(a, b, odd), disk.unite(a, b, odd));
  }
  EXPECT_EQ(mem.consistent(), disk.consistent());
}

}  // namespace
