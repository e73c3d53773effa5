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
// level (40 KiB for a striped first level). The buckets of a large range are sorted on
// all threads (TBB), and so is its first level: each bucket's place is cut in kStripes
// stripes, stripe s of every bucket permuted by one task (cycles that stay within stripe
// s: a record whose stripe of its bucket is full stays where it is), then each stripe's
// misplaced records moved to its end and those permuted by cycles on one thread
// (PARADIS, Cho et al. 2015, with one repair round). Each task touches its own stripes
// only and the repair is serial, so the result depends on kStripes, not on the threads or
// their timing.

#include <oneapi/tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <type_traits>
#include <tuple>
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
constexpr std::size_t kStriped = std::size_t(1) << 20;   // records whose first level goes to all threads
constexpr std::size_t kStripes = 8;

inline int highest_bit(std::uint64_t x) { return 63 - __builtin_clzll(x); }

// Permutes a[0, n) so that bucket b's records (digit(r) == b) fill [start[b], start[b + 1]),
// on one thread: each record moved once, along a cycle, into the next free slot of its
// bucket.
template <class R, class Digit>
void permute(R* a, const std::array<std::size_t, kBuckets + 1>& start, const Digit& digit) {
  std::array<std::size_t, kBuckets> next;
  std::copy(start.begin(), start.end() - 1, next.begin());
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
}

// The same on all threads, in stripes (see above).
template <class R, class Digit>
void permute_striped(R* a, const std::array<std::size_t, kBuckets + 1>& start, const Digit& digit) {
  // Stripe s of bucket b: [cut(b, s), cut(b, s + 1)).
  auto cut = [&](std::size_t b, std::size_t s) { return start[b] + (start[b + 1] - start[b]) * s / kStripes; };
  // ends[s][b]: where stripe s of bucket b's misplaced records begin once moved to its end.
  std::array<std::array<std::size_t, kBuckets>, kStripes> ends;
  tbb::parallel_for(std::size_t(0), kStripes, [&](std::size_t s) {
    std::array<std::size_t, kBuckets> head, tail;
    for (std::size_t b = 0; b < kBuckets; ++b) head[b] = cut(b, s), tail[b] = cut(b, s + 1);
    for (std::size_t b = 0; b < kBuckets; ++b) {
      for (; head[b] < tail[b]; ++head[b]) {
        R x = a[head[b]];
        std::size_t d = digit(x);
        while (d != b && head[d] < tail[d]) {
          std::swap(x, a[head[d]++]);
          d = digit(x);
        }
        a[head[b]] = x;  // in its bucket, or misplaced: its own stripe there is full
      }
    }
    for (std::size_t b = 0; b < kBuckets; ++b)
      ends[s][b] = static_cast<std::size_t>(
          std::partition(a + cut(b, s), a + cut(b, s + 1), [&](const R& r) { return digit(r) == b; }) - a);
  });
  // The misplaced records: in bucket b, [ends[s][b], cut(b, s + 1)) for each stripe s, as
  // many slots as the records of b misplaced elsewhere. Cycles through those slots.
  std::array<std::size_t, kBuckets> stripe{}, at;
  for (std::size_t b = 0; b < kBuckets; ++b) at[b] = ends[0][b];
  auto free_slot = [&](std::size_t b) -> std::size_t* {  // bucket b's next misplaced slot, or none
    while (stripe[b] < kStripes && at[b] == cut(b, stripe[b] + 1))
      if (++stripe[b] < kStripes) at[b] = ends[stripe[b]][b];
    return stripe[b] < kStripes ? &at[b] : nullptr;
  };
  for (std::size_t b = 0; b < kBuckets; ++b) {
    for (std::size_t* slot; (slot = free_slot(b));) {
      R x = a[*slot];
      std::size_t d = digit(x);
      while (d != b) {
        std::size_t* to = free_slot(d);  // (there is one: the slots and the records balance)
        std::swap(x, a[(*to)++]);
        d = digit(x);
      }
      a[(*slot)++] = x;
    }
  }
}

template <class R, class Less>
void sort_range(R* a, std::size_t n, Less less) {
  if (n <= kSmall) {
    std::sort(a, a + n, less);
    return;
  }
  const bool striped = n >= kStriped;
  auto key_range = [&](std::size_t i0, std::size_t i1) {
    std::pair<std::uint64_t, std::uint64_t> r{radix_key(a[i0]), radix_key(a[i0])};
    for (std::size_t i = i0 + 1; i < i1; ++i) {
      const std::uint64_t k = radix_key(a[i]);
      r.first = std::min(r.first, k);
      r.second = std::max(r.second, k);
    }
    return r;
  };
  std::uint64_t lo, hi;
  if (striped) {
    std::array<std::pair<std::uint64_t, std::uint64_t>, kStripes> part;
    tbb::parallel_for(std::size_t(0), kStripes,
                      [&](std::size_t s) { part[s] = key_range(n * s / kStripes, n * (s + 1) / kStripes); });
    lo = part[0].first, hi = part[0].second;
    for (const auto& p : part) lo = std::min(lo, p.first), hi = std::max(hi, p.second);
  } else {
    std::tie(lo, hi) = key_range(0, n);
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
  if (striped) {
    std::array<std::array<std::size_t, kBuckets>, kStripes> count{};
    tbb::parallel_for(std::size_t(0), kStripes, [&](std::size_t s) {
      for (std::size_t i = n * s / kStripes; i < n * (s + 1) / kStripes; ++i) ++count[s][digit(a[i])];
    });
    for (const auto& c : count)
      for (std::size_t b = 0; b < kBuckets; ++b) start[b + 1] += c[b];
  } else {
    for (std::size_t i = 0; i < n; ++i) ++start[digit(a[i]) + 1];
  }
  for (std::size_t b = 0; b < kBuckets; ++b) start[b + 1] += start[b];
  if (striped)
    permute_striped(a, start, digit);
  else
    permute(a, start, digit);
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
