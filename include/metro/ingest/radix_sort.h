#pragma once
// An in-place most-significant-digit radix sort for records with an integer key prefix:
// what the external sorts use for the ingest's records instead of a comparison sort.
//
// A record type opts in with a free function `std::uint64_t radix_key(const R&)` (found by
// argument-dependent lookup) that is a prefix of its order: key(a) < key(b) implies a < b,
// and a < b implies key(a) <= key(b). The records are distributed by 8 bits of the key at a
// time (American flag sort: counted, then permuted in place by cycles), from the highest
// bit in which a bucket's keys differ; a bucket of few records, or of one key, is finished
// by std::sort with the full order. For records that the order ranks strictly (or whose
// ties are equal bytes) the result is the one every sort gives, so swapping this for a
// comparison sort changes no bit downstream.
//
// Cost: one pass over a bucket for its key range, one to count and one to permute per
// level, about ceil(log2(n) / 8) levels on keys spread evenly; no memory beyond 2 KiB a
// level. The buckets of a large range are sorted on all threads (TBB).

#include <oneapi/tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <type_traits>
#include <utility>

namespace metro {

template <class R, class = void>
struct HasRadixKey : std::false_type {};
template <class R>
struct HasRadixKey<R, std::void_t<decltype(radix_key(std::declval<const R&>()))>> : std::true_type {};

namespace radix_detail {

constexpr int kDigitBits = 8;
constexpr std::size_t kBuckets = std::size_t(1) << kDigitBits;
constexpr std::size_t kSmall = 64;                      // records std::sort finishes
constexpr std::size_t kParallel = std::size_t(1) << 15;  // records whose buckets go to all threads

inline int highest_bit(std::uint64_t x) { return 63 - __builtin_clzll(x); }

template <class R, class Less>
void sort_range(R* a, std::size_t n, Less less) {
  if (n <= kSmall) {
    std::sort(a, a + n, less);
    return;
  }
  std::uint64_t lo = radix_key(a[0]), hi = lo;
  for (std::size_t i = 1; i < n; ++i) {
    const std::uint64_t k = radix_key(a[i]);
    lo = std::min(lo, k);
    hi = std::max(hi, k);
  }
  if (lo == hi) {  // one key: the rest of the order decides
    std::sort(a, a + n, less);
    return;
  }
  // The keys share every bit above `top`; the digit is the kDigitBits from there down.
  const int top = highest_bit(lo ^ hi);
  const int shift = std::max(0, top + 1 - kDigitBits);
  const std::uint64_t mask = (std::uint64_t(1) << (top + 1 - shift)) - 1;
  auto digit = [&](const R& r) { return static_cast<std::size_t>((radix_key(r) >> shift) & mask); };
  std::array<std::size_t, kBuckets + 1> start{};
  for (std::size_t i = 0; i < n; ++i) ++start[digit(a[i]) + 1];
  for (std::size_t b = 0; b < kBuckets; ++b) start[b + 1] += start[b];
  std::array<std::size_t, kBuckets> next;
  std::copy(start.begin(), start.end() - 1, next.begin());
  // Each record moved once: along a cycle, into the next free slot of its bucket.
  for (std::size_t b = 0; b < kBuckets; ++b) {
    while (next[b] < start[b + 1]) {
      R x = a[next[b]];
      std::size_t d = digit(x);
      while (d != b) {
        std::swap(x, a[next[d]++]);
        d = digit(x);
      }
      a[next[b]++] = x;
    }
  }
  auto bucket = [&](std::size_t b) {
    if (start[b + 1] - start[b] > 1) sort_range(a + start[b], start[b + 1] - start[b], less);
  };
  if (n >= kParallel)
    tbb::parallel_for(std::size_t(0), kBuckets, bucket);
  else
    for (std::size_t b = 0; b < kBuckets; ++b) bucket(b);
}

}  // namespace radix_detail

// Sorts [first, last) by `less`, whose order radix_key must prefix (see above).
template <class R, class Less>
void radix_sort(R* first, R* last, Less less) {
  static_assert(HasRadixKey<R>::value, "radix_sort needs radix_key(const R&)");
  radix_detail::sort_range(first, static_cast<std::size_t>(last - first), less);
}

}  // namespace metro
