// Exact area-weighted percentiles (SPEC.md): against a brute force with exact cumulative
// sums, for any block order, ties, and pass sizes that force every level of narrowing.

#include <gtest/gtest.h>
#include <oneapi/tbb/global_control.h>

#include <algorithm>
#include <condition_variable>
#include <mutex>
#include <random>
#include <thread>

#include "metro/accumulate/exact_sum.h"
#include "metro/accumulate/percentiles.h"
#include "metro/core/error.h"

using namespace metro;

namespace {

// The smallest value whose cumulative weight reaches p of the total, by sorting.
double brute(std::vector<std::pair<double, double>> v, const PercentileSpec& p) {
  for (auto& x : v) x.first = std::fabs(x.first);
  std::sort(v.begin(), v.end());
  ExactSum total;
  for (auto& x : v) total.add(x.second);
  ExactSum c;
  for (std::size_t i = 0; i < v.size();) {
    std::size_t j = i;
    while (j < v.size() && v[j].first == v[i].first) c.add(v[j++].second);
    ExactSum d = c.scaled(p.den);
    d += total.scaled(-p.num);
    if (d.value() >= 0) return v[i].first;
    i = j;
  }
  return v.back().first;
}

SamplePass pass_of(const std::vector<std::pair<double, double>>& v, std::size_t block) {
  return [&v, block](const std::function<void(const double*, const double*, std::size_t)>& visit) {
    std::vector<double> e, w;
    for (std::size_t i = 0; i < v.size(); i += block) {
      e.clear();
      w.clear();
      for (std::size_t k = i; k < std::min(v.size(), i + block); ++k) {
        e.push_back(v[k].first);
        w.push_back(v[k].second);
      }
      visit(e.data(), w.data(), e.size());
    }
  };
}

TEST(Percentiles, ParseGivesExactFractions) {
  const PercentileSpec p = parse_percentile("99.9");
  EXPECT_EQ(p.label, "99.9");
  EXPECT_EQ(p.num, 999);
  EXPECT_EQ(p.den, 1000);
  EXPECT_EQ(parse_percentile("50").label, "50");
  EXPECT_EQ(parse_percentile("050.50").label, "50.5");
  EXPECT_EQ(parse_percentile("0.001").num, 1);
  EXPECT_EQ(parse_percentile("0.001").den, 100000);
  EXPECT_EQ(parse_percentile("100").num, 100);
  for (const char* bad : {"101", "-1", "abc", "1e2", "99.1234567", "", "5.5.5"}) EXPECT_THROW(parse_percentile(bad), UsageError) << bad;
  ASSERT_EQ(default_percentiles().size(), 5u);
  EXPECT_EQ(default_percentiles()[4].label, "99.9");
}

TEST(Percentiles, MatchABruteForceAtEveryLevel) {
  std::mt19937_64 rng(11);
  std::vector<PercentileSpec> ps = default_percentiles();
  for (const char* t : {"0", "0.5", "12.345678", "100", "99.99"}) ps.push_back(parse_percentile(t));
  for (int trial = 0; trial < 12; ++trial) {
    std::vector<std::pair<double, double>> v;
    const std::size_t n = 1 + rng() % 20000;
    std::lognormal_distribution<double> err(-8, 2);
    std::uniform_real_distribution<double> wt(1e-9, 1e-7);
    for (std::size_t i = 0; i < n; ++i) {
      double e = trial % 4 == 0 ? std::round(err(rng) * 1e5) / 1e5 : err(rng);  // ties in some trials
      if (i % 7 == 0) e = -e;                                                   // signed errors: |e| counts
      if (trial == 5) e = 0;                                                   // every sample at zero
      const double w = trial % 3 == 0 ? 4e-8 : wt(rng);                        // one weight for all, or many
      v.push_back({e, w});
    }
    for (std::size_t limit : {std::size_t(0), std::size_t(50), std::size_t(1) << 30}) {
      const std::vector<double> got = exact_percentiles(pass_of(v, 1 + rng() % 1000), ps, limit);
      std::shuffle(v.begin(), v.end(), rng);  // another order for the next one
      for (std::size_t q = 0; q < ps.size(); ++q)
        EXPECT_EQ(got[q], brute(v, ps[q])) << "trial " << trial << " limit " << limit << " p " << ps[q].label;
    }
  }
}

// Targets exactly on a bin's edge, where the double sums cannot decide (equal weights: the
// cumulative sum reaches p exactly at a value), and weights of every magnitude, whose
// double sums round: the exact histograms decide them.
TEST(Percentiles, TargetsOnABinEdgeAndWeightsOfEveryMagnitude) {
  std::vector<PercentileSpec> ps = default_percentiles();
  for (const char* t : {"25", "75", "1", "0.1"}) ps.push_back(parse_percentile(t));
  std::mt19937_64 rng(5);
  for (int trial = 0; trial < 6; ++trial) {
    std::vector<std::pair<double, double>> v;
    for (int i = 1; i <= 1000; ++i) {
      // Distinct values one bin (or a few) apart, or values spread over octaves.
      const double e = trial < 3 ? 32 + i * (trial + 1) : std::ldexp(1.0 + i / 1000.0, i % 40 - 20);
      const double w = trial % 2 == 0 ? 1.0 : std::ldexp(1.0, static_cast<int>(rng() % 200) - 100);
      v.push_back({e, w});
    }
    std::shuffle(v.begin(), v.end(), rng);
    for (std::size_t limit : {std::size_t(0), std::size_t(10)}) {
      const std::vector<double> got = exact_percentiles(pass_of(v, 97), ps, limit);
      for (std::size_t q = 0; q < ps.size(); ++q)
        EXPECT_EQ(got[q], brute(v, ps[q])) << "trial " << trial << " limit " << limit << " p " << ps[q].label;
    }
  }
}

// Processes that each pass over a part of the samples (under mpirun, docs/distributed.md),
// simulated by threads: an exchange gives every part every part's bytes, in part order.
class ThreadExchange {
public:
  explicit ThreadExchange(std::size_t parts) : parts_(parts), bytes_(parts) {}
  std::vector<std::string> exchange(std::size_t part, const std::string& mine) {
    std::unique_lock<std::mutex> l(m_);
    const std::uint64_t round = round_;
    bytes_[part] = mine;
    if (++arrived_ == parts_) {
      done_ = bytes_;
      arrived_ = 0;
      ++round_;
      cv_.notify_all();
    } else {
      cv_.wait(l, [&] { return round_ != round; });
    }
    return done_;
  }

private:
  std::size_t parts_, arrived_ = 0;
  std::uint64_t round_ = 0;
  std::vector<std::string> bytes_, done_;
  std::mutex m_;
  std::condition_variable cv_;
};

// Split into 1 to 5 parts of any sizes (one of them empty), every part gets the values of
// one pass over all the samples, with every gather limit (so every level of narrowing,
// the exact histograms and the gathered ranges across the parts).
TEST(Percentiles, PartsThatExchangeTheirPassesGiveTheValuesOfTheWhole) {
  std::mt19937_64 rng(23);
  std::vector<PercentileSpec> ps = default_percentiles();
  for (const char* t : {"0", "25", "100", "99.99"}) ps.push_back(parse_percentile(t));
  for (int trial = 0; trial < 5; ++trial) {
    std::vector<std::pair<double, double>> v;
    const std::size_t n = 1 + rng() % 20000;
    std::lognormal_distribution<double> err(-8, 2);
    for (std::size_t i = 0; i < n; ++i) {
      const double e = trial % 2 == 0 ? std::round(err(rng) * 1e4) / 1e4 : err(rng);
      const double w =
          trial % 3 == 0 ? 1.0 : std::ldexp(1.0 + (rng() % 1000) / 1000.0, static_cast<int>(rng() % 60) - 30);
      v.push_back({(i % 5 == 0) ? -e : e, w});
    }
    std::vector<double> expect;
    for (const PercentileSpec& p : ps) expect.push_back(brute(v, p));
    for (std::size_t parts = 1; parts <= 5; ++parts) {
      // Part k: the samples between cuts k and k + 1 (the last cut repeated: an empty part).
      std::vector<std::size_t> cut = {0};
      for (std::size_t k = 1; k < parts; ++k) cut.push_back(rng() % (n + 1));
      std::sort(cut.begin(), cut.end());
      if (parts > 2) cut[1] = cut[2];
      cut.push_back(n);
      for (std::size_t limit : {std::size_t(0), std::size_t(40), std::size_t(1) << 30}) {
        ThreadExchange ex(parts);
        std::vector<std::vector<double>> got(parts);
        std::vector<std::vector<std::pair<double, double>>> mine(parts);
        for (std::size_t k = 0; k < parts; ++k) mine[k].assign(v.begin() + cut[k], v.begin() + cut[k + 1]);
        std::vector<std::thread> threads;
        for (std::size_t k = 0; k < parts; ++k)
          threads.emplace_back([&, k] {
            got[k] = exact_percentiles(pass_of(mine[k], 1 + k * 37), ps, limit,
                                       [&](const std::string& b) { return ex.exchange(k, b); });
          });
        for (auto& t : threads) t.join();
        for (std::size_t k = 0; k < parts; ++k)
          for (std::size_t q = 0; q < ps.size(); ++q)
            EXPECT_EQ(got[k][q], expect[q])
                << "trial " << trial << ", " << parts << " parts, part " << k << ", limit " << limit << ", p "
                << ps[q].label;
      }
    }
  }
}

// A pass's blocks split among threads (kPassGrain, 4096 samples a task), each summing its
// own histogram: on 1 thread and on 4, with blocks of up to 200,000 samples, the values of
// the brute force, whatever thread took which samples. Weights of every magnitude (double
// sums that round) and equal ones on values a bin apart (targets on a bin's edge).
TEST(Percentiles, ThreadsSplittingAPassGiveTheValuesOfOne) {
  std::mt19937_64 rng(31);
  std::vector<PercentileSpec> ps = default_percentiles();
  for (const char* t : {"0", "25", "75", "100", "99.99", "0.1"}) ps.push_back(parse_percentile(t));
  for (int trial = 0; trial < 4; ++trial) {
    std::vector<std::pair<double, double>> v;
    const std::size_t n = 150000 + rng() % 100000;
    std::lognormal_distribution<double> err(-8, 2);
    for (std::size_t i = 0; i < n; ++i) {
      const double e = trial % 2 == 0 ? 32 + static_cast<double>(i % 5000) : err(rng);
      const double w = trial < 2 ? 1.0 : std::ldexp(1.0 + (rng() % 1000) / 1000.0, static_cast<int>(rng() % 200) - 100);
      v.push_back({(i % 3 == 0) ? -e : e, w});
    }
    std::shuffle(v.begin(), v.end(), rng);
    std::vector<double> expect;
    for (const PercentileSpec& p : ps) expect.push_back(brute(v, p));
    for (int threads : {1, 4})
      for (std::size_t limit : {std::size_t(0), std::size_t(3000), std::size_t(1) << 30}) {
        tbb::global_control gc(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(threads));
        const std::vector<double> got = exact_percentiles(pass_of(v, 200000), ps, limit);
        for (std::size_t q = 0; q < ps.size(); ++q)
          EXPECT_EQ(got[q], expect[q]) << "trial " << trial << ", " << threads << " threads, limit " << limit << ", p "
                                       << ps[q].label;
      }
  }
}

TEST(Percentiles, NoSamplesGiveNaN) {
  std::vector<std::pair<double, double>> none;
  const auto got = exact_percentiles(pass_of(none, 10), default_percentiles(), 100);
  for (double g : got) EXPECT_TRUE(std::isnan(g));
}

}  // namespace

#include "helpers.h"

namespace {

std::string percentiles_of(const std::string& json, const std::string& side = "forward") {
  const std::size_t s = json.find("\"" + side + "\"");
  const std::size_t p = json.find("\"percentiles\":", s);
  return json.substr(p, json.find('}', p) - p + 1);
}

// The same percentiles from a side's spill (in memory, or in a file under a small budget)
// as from its run file, and a query asks for others from the file alone.
TEST(Percentiles, SameFromTheSpillTheRunFileAndAQuery) {
  using namespace metro::test;
  if (!have_datasets()) GTEST_SKIP();
  Scratch s;
  const std::string a = datasets() + "/stanford_bunny/reconstruction/bun_zipper.ply";
  const std::string b = datasets() + "/stanford_bunny/reconstruction/bun_zipper_res3.ply";
  const RunResult big = run_metro(a + " " + b + " -q -t --json -");
  const RunResult small = run_metro(a + " " + b + " -q -t --json - --memory-limit 32M");  // 14 MB of values: a file
  const RunResult run = run_metro(a + " " + b + " -q -t --json - -o " + s.path("r.h5"));
  ASSERT_EQ(big.code, 0) << big.err;
  ASSERT_EQ(small.code, 0) << small.err;
  ASSERT_EQ(run.code, 0) << run.err;
  const std::string p = percentiles_of(big.out);
  EXPECT_NE(p.find("\"99.9\":"), std::string::npos) << p;
  EXPECT_EQ(percentiles_of(small.out), p);
  EXPECT_EQ(percentiles_of(run.out), p);
  const RunResult q = run_metro("query " + s.path("r.h5") + " summary --json -");
  EXPECT_EQ(percentiles_of(q.out), p);
  const RunResult q2 = run_metro("query " + s.path("r.h5") + " summary --json - --percentiles 50,99.5");
  ASSERT_EQ(q2.code, 0) << q2.err;
  const std::string p2 = percentiles_of(q2.out);
  EXPECT_EQ(p2.substr(0, p2.find(',')), p.substr(0, p.find(',')));  // the same median
  EXPECT_NE(p2.find("\"99.5\":"), std::string::npos) << p2;
  EXPECT_EQ(p2.find("\"90\":"), std::string::npos) << p2;
  // Read once into memory (above), or under 32M (14 MB of values: beyond a quarter of it)
  // read from the file at every pass: the same values.
  const RunResult q3 = run_metro("query " + s.path("r.h5") + " summary --json - --percentiles 50,99.5 --memory-limit 32M");
  ASSERT_EQ(q3.code, 0) << q3.err;
  EXPECT_EQ(percentiles_of(q3.out), p2);
  EXPECT_EQ(run_metro("query " + s.path("r.h5") + " summary --percentiles 101").code, 1);
}

}  // namespace
