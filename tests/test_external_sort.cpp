#include <gtest/gtest.h>

#include <sys/stat.h>

#include <algorithm>
#include <filesystem>
#include <random>

#include "helpers.h"
#include <oneapi/tbb/global_control.h>

#include "metro/ingest/external_sort.h"
#include "metro/ingest/radix_sort.h"

using namespace metro;

namespace {

struct Rec {
  std::uint64_t key;
  std::uint32_t id;
  float payload;
  bool operator<(const Rec& o) const { return key != o.key ? key < o.key : id < o.id; }
};

// The same, sorted by radix (radix_sort.h): its key's upper bits, a prefix of the order.
struct RadixRec {
  std::uint64_t key;
  std::uint32_t id;
  float payload;
  bool operator<(const RadixRec& o) const { return key != o.key ? key < o.key : id < o.id; }
};
std::uint64_t radix_key(const RadixRec& r) { return r.key >> 3; }
static_assert(HasRadixKey<RadixRec>::value && !HasRadixKey<Rec>::value);

template <class R>
std::vector<R> sorted_with(std::size_t memory, const std::vector<R>& in, TempDir& tmp, bool& spilled,
                           std::size_t merge = 0, bool halves = false) {
  ExternalSorter<R> s(memory, tmp, "t");
  s.spill_by_halves(halves);
  for (const R& r : in) s.push(r);
  s.finish(merge);
  spilled = s.spilled();
  std::vector<R> out;
  R r;
  while (s.next(r)) out.push_back(r);
  return out;
}

// Every output the records of `ref` in its order.
template <class R>
void expect_order(const std::vector<std::vector<R>>& outs, const std::vector<R>& ref) {
  for (std::size_t o = 0; o < outs.size(); ++o) {
    ASSERT_EQ(outs[o].size(), ref.size()) << "output " << o;
    for (std::size_t i = 0; i < ref.size(); ++i) ASSERT_EQ(outs[o][i].id, ref[i].id) << "output " << o << " at " << i;
  }
}

TEST(ExternalSort, SpilledAndInMemorySortsAgree) {
  test::Scratch scratch;
  std::mt19937_64 rng(1);
  std::vector<Rec> in(300000);
  for (std::uint32_t i = 0; i < in.size(); ++i) in[i] = {rng() % 5000, i, float(i)};
  std::vector<Rec> ref = in;
  std::sort(ref.begin(), ref.end());
  bool spilled = false;
  auto big = sorted_with(std::size_t(64) << 20, in, scratch.dir(), spilled);
  EXPECT_FALSE(spilled);
  // 1 MiB buffers: 300k x 16 B = 4.6 MB in about five runs.
  auto small = sorted_with(std::size_t(1) << 20, in, scratch.dir(), spilled);
  EXPECT_TRUE(spilled);
  // A merge budget for only two read buffers at a time forces multi-pass merging.
  auto multipass = sorted_with(std::size_t(1) << 20, in, scratch.dir(), spilled, 2 * ExternalSorter<Rec>::kMinReadBuffer);
  expect_order({big, small, multipass}, ref);
}

// The radix sort gives std::sort's order on keys spread over all 64 bits, on keys that
// share their upper bits, on few keys (the rest of the order deciding), on one key, on
// keys in order and in reverse order (the striped first level's stripes then hold the
// records of other stripes: its repair moves them), and at every size around its
// small-range, parallel and striped thresholds.
TEST(ExternalSort, RadixSortIsStdSort) {
  std::mt19937_64 rng(7);
  const std::vector<std::size_t> sizes = {
      0, 1, 2, 63, 64, 65, 300, 5000, 40000, 300000, radix_detail::kStriped - 1, radix_detail::kStriped, 1500007};
  for (int kind = 0; kind < 7; ++kind) {
    for (std::size_t n : sizes) {
      std::vector<RadixRec> in(n);
      for (std::uint32_t i = 0; i < n; ++i) {
        std::uint64_t k = rng();
        if (kind == 1) k = 0xABCD000000000000ull | (k & 0xFFFFFFull);  // shared upper bits
        if (kind == 2) k %= 7;                                         // few keys
        if (kind == 3) k = 42;                                         // one key
        if (kind == 4) k = (k & 0xF) << 40 | (k >> 60);                // two far groups of bits
        if (kind == 5) k = std::uint64_t(i) << 20;                     // in order
        if (kind == 6) k = std::uint64_t(n - i) << 20;                 // in reverse order
        in[i] = {k, static_cast<std::uint32_t>(rng()), float(i)};
      }
      std::vector<RadixRec> ref = in, got = in;
      std::sort(ref.begin(), ref.end());
      radix_sort(got.data(), got.data() + got.size(), std::less<RadixRec>());
      ASSERT_EQ(got.size(), ref.size());
      for (std::size_t i = 0; i < n; ++i) {
        ASSERT_EQ(got[i].key, ref[i].key) << "kind " << kind << " n " << n << " at " << i;
        ASSERT_EQ(got[i].id, ref[i].id) << "kind " << kind << " n " << n << " at " << i;
      }
    }
  }
}

// Records whose order leaves ties of different bytes (the stars, ordered by vertex alone)
// come out of the radix sort in one order whatever the threads: its striped first level's
// tasks each touch their own stripes, and its repair runs on one thread.
TEST(ExternalSort, RadixSortOfTiesIsTheSameOnAnyThreads) {
  std::mt19937_64 rng(11);
  std::vector<RadixRec> in(radix_detail::kStriped + 4321);
  for (std::uint32_t i = 0; i < in.size(); ++i) in[i] = {rng() % 100003 << 3, i, float(i)};
  const auto by_key = [](const RadixRec& a, const RadixRec& b) { return a.key < b.key; };
  std::vector<std::vector<RadixRec>> got;
  for (int threads : {1, 2, 4}) {
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
    got.push_back(in);
    radix_sort(got.back().data(), got.back().data() + in.size(), by_key);
    ASSERT_TRUE(std::is_sorted(got.back().begin(), got.back().end(), by_key));
  }
  for (std::size_t t = 1; t < got.size(); ++t)
    for (std::size_t i = 0; i < in.size(); ++i)
      ASSERT_EQ(got[t][i].id, got[0][i].id) << "threads case " << t << " at " << i;
}

// Sorted by radix, in memory, spilled whole, by halves on a thread of their own (merged in
// one pass and in several), and asked for halves on one thread (spilled whole): one order.
TEST(ExternalSort, SpillingByHalvesAndByRadixAgree) {
  test::Scratch scratch;
  std::mt19937_64 rng(3);
  std::vector<RadixRec> in(400000);
  for (std::uint32_t i = 0; i < in.size(); ++i) in[i] = {rng() % 100000, i, float(i)};
  std::vector<RadixRec> ref = in;
  std::sort(ref.begin(), ref.end());
  std::vector<std::vector<RadixRec>> outs;
  bool spilled = false;
  outs.push_back(sorted_with(std::size_t(64) << 20, in, scratch.dir(), spilled));
  EXPECT_FALSE(spilled);
  outs.push_back(sorted_with(std::size_t(1) << 20, in, scratch.dir(), spilled));
  EXPECT_TRUE(spilled);
  for (std::size_t merge : {std::size_t(0), 2 * ExternalSorter<RadixRec>::kMinReadBuffer})
    outs.push_back(sorted_with(std::size_t(1) << 20, in, scratch.dir(), spilled, merge, true));
  {
    tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
    outs.push_back(sorted_with(std::size_t(1) << 20, in, scratch.dir(), spilled, 0, true));
    EXPECT_TRUE(spilled);
  }
  expect_order(outs, ref);
  EXPECT_TRUE(std::filesystem::is_empty(scratch.dir().path()));
}

TEST(ExternalSort, RunFilesAreRemoved) {
  test::Scratch scratch;
  {
    ExternalSorter<Rec> s(std::size_t(1) << 20, scratch.dir(), "t");
    for (std::uint32_t i = 0; i < 200000; ++i) s.push({200000u - i, i, 0});
    s.finish();
    Rec r;
    ASSERT_TRUE(s.next(r));
    EXPECT_EQ(r.key, 1u);
    EXPECT_TRUE(s.spilled());
  }
  std::string ls = "ls " + scratch.dir().path() + " | wc -l";
  FILE* p = popen(ls.c_str(), "r");
  int n = -1;
  ASSERT_EQ(fscanf(p, "%d", &n), 1);
  pclose(p);
  EXPECT_EQ(n, 0);
}

// The scratch meter counts a sorter's run files while they live (timing.scratch_peak_bytes).
TEST(ExternalSort, ScratchMeterCountsTheRuns) {
  test::Scratch scratch;
  const std::uint64_t before = scratch_bytes();
  {
    ExternalSorter<Rec> s(std::size_t(1) << 20, scratch.dir(), "t");
    for (std::uint32_t i = 0; i < 200000; ++i) s.push({200000u - i, i, 0});
    s.finish();
    EXPECT_TRUE(s.spilled());
    std::uint64_t files = 0;
    for (const auto& e : std::filesystem::recursive_directory_iterator(scratch.path("")))
      if (e.is_regular_file()) files += e.file_size();
    EXPECT_GT(files, 0u);
    EXPECT_EQ(scratch_bytes(), before + files);
    EXPECT_GE(scratch_peak_bytes(), before + files);
  }
  EXPECT_EQ(scratch_bytes(), before);
}

// The blocks the files under `dir` hold on the disk.
std::uint64_t disk_bytes(const std::string& dir) {
  std::uint64_t b = 0;
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir)) {
    struct stat st {};
    if (e.is_regular_file() && ::stat(e.path().c_str(), &st) == 0) b += static_cast<std::uint64_t>(st.st_blocks) * 512;
  }
  return b;
}

// A merge gives back what it has read: the runs shrink as their records come out, on the
// scratch meter and on the disk, and the output is the same.
TEST(ExternalSort, AMergeGivesBackWhatItHasRead) {
  test::Scratch scratch;
  const std::uint64_t before = scratch_bytes();
  std::mt19937_64 rng(3);
  const std::uint32_t n = 400000;  // 6.4 MB in runs of 1 MB
  std::vector<Rec> in(n);
  for (std::uint32_t i = 0; i < n; ++i) in[i] = {rng(), i, float(i)};
  ExternalSorter<Rec> s(std::size_t(1) << 20, scratch.dir(), "t");
  for (const Rec& r : in) s.push(r);
  s.finish();
  ASSERT_TRUE(s.spilled());
  const std::uint64_t full = scratch_bytes() - before, on_disk = disk_bytes(scratch.path(""));
  EXPECT_GE(full, n * sizeof(Rec) / 4);  // (packed: random keys, sequential ids)
  EXPECT_GE(on_disk, n * sizeof(Rec) / 4);
  std::vector<Rec> out;
  Rec r;
  while (out.size() < n / 8 * 7 && s.next(r)) out.push_back(r);
  EXPECT_LT(scratch_bytes() - before, full / 2);
  EXPECT_LT(disk_bytes(scratch.path("")), on_disk / 2);
  while (s.next(r)) out.push_back(r);
  std::sort(in.begin(), in.end());
  ASSERT_EQ(out.size(), in.size());
  for (std::uint32_t i = 0; i < n; ++i) ASSERT_TRUE(out[i].key == in[i].key && out[i].id == in[i].id) << i;
}

TEST(ExternalSort, TakesTheBufferWhenItNeverSpilled) {
  test::Scratch scratch;
  ExternalSorter<Rec> s(std::size_t(8) << 20, scratch.dir(), "t");
  for (std::uint32_t i = 0; i < 1000; ++i) s.push({1000u - i, i, 0});
  s.finish();
  std::vector<Rec> v;
  ASSERT_TRUE(s.take_in_memory(v));
  ASSERT_EQ(v.size(), 1000u);
  EXPECT_TRUE(std::is_sorted(v.begin(), v.end()));
}

}  // namespace

namespace {

#pragma pack(push, 1)
struct Odd {  // 13 bytes: frames of 5,041 records, not a power of two
  std::uint64_t key;
  std::uint32_t id;
  std::uint8_t tag;
};
#pragma pack(pop)

std::vector<Odd> read_packed(const std::string& path, std::size_t buffer) {
  PackedReader<Odd> r(path, buffer);
  std::vector<Odd> out;
  Odd o;
  while (r.next(o)) out.push_back(o);
  return out;
}

}  // namespace

// Packed runs give back what was written, through either writer and any read buffer; the
// two writers write the same bytes; sorted keys pack small; a truncated or corrupt file is
// an IoError, never a wrong record.
TEST(PackedFile, RoundTripsAndRefusesDamage) {
  test::Scratch scratch;
  std::mt19937_64 rng(9);
  for (bool random : {false, true}) {
    SCOPED_TRACE(random);
    std::vector<Odd> in(123457);
    for (std::size_t i = 0; i < in.size(); ++i)
      in[i] = {random ? rng() : 1000 + 3 * i, static_cast<std::uint32_t>(i), static_cast<std::uint8_t>(i % 7)};
    const std::string a = scratch.path(random ? "ra" : "sa"), b = scratch.path(random ? "rb" : "sb");
    PackedWriter<Odd>::write_all_records(a, in);
    {
      PackedWriter<Odd> w(b, std::size_t(1) << 16);
      for (const Odd& o : in) w.push(o);
      w.close();
    }
    const std::string bytes = test::read_file(a);
    EXPECT_EQ(bytes, test::read_file(b));
    if (!random) {
      EXPECT_LT(bytes.size(), in.size() * sizeof(Odd) / 4);
    }
    EXPECT_LT(bytes.size(), in.size() * sizeof(Odd) + 4096);
    for (std::size_t buffer : {std::size_t(1), std::size_t(1) << 20}) {
      test::write_file(a, bytes);
      const std::vector<Odd> out = read_packed(a, buffer);
      ASSERT_EQ(out.size(), in.size());
      EXPECT_EQ(std::memcmp(out.data(), in.data(), in.size() * sizeof(Odd)), 0);
    }
    test::write_file(a, bytes.substr(0, bytes.size() - 5));
    EXPECT_THROW(read_packed(a, 1 << 16), IoError);
    test::write_file(a, bytes.substr(0, bytes.size() / 2));
    EXPECT_THROW(read_packed(a, 1 << 16), IoError);
    std::string bad = bytes;
    bad[4] = static_cast<char>(bad[4] ^ 0x40);  // the first frame's packed size
    test::write_file(a, bad);
    EXPECT_THROW(read_packed(a, 1 << 16), IoError);
    bad = bytes;
    bad[1] = static_cast<char>(bad[1] ^ 0x01);  // its raw size: not a whole record
    test::write_file(a, bad);
    EXPECT_THROW(read_packed(a, 1 << 16), IoError);
  }
}
