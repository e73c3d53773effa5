#include "metro/accumulate/percentiles.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include <oneapi/tbb/blocked_range.h>
#include <oneapi/tbb/enumerable_thread_specific.h>
#include <oneapi/tbb/parallel_for.h>

#include "metro/accumulate/exact_sum.h"
#include "metro/core/error.h"
#include "metro/core/parse_number.h"

namespace metro {

PercentileSpec parse_percentile(const std::string& text) {
  double v;
  if (!parse_double(text, v) || !(v >= 0 && v <= 100)) throw UsageError("a percentile must be a number in [0, 100] (got '" + text + "')");
  // Digits only: "99.9" -> 999 / 1000 of the total.
  std::string digits;
  int decimals = -1;
  for (char c : text) {
    if (c == '.') {
      if (decimals >= 0) throw UsageError("invalid percentile '" + text + "'");
      decimals = 0;
    } else if (c >= '0' && c <= '9') {
      digits += c;
      if (decimals >= 0) ++decimals;
    } else {
      throw UsageError("a percentile is written with digits and a point, e.g. 99.9 (got '" + text + "')");
    }
  }
  decimals = std::max(decimals, 0);
  while (decimals > 0 && digits.back() == '0') {  // 99.90 is 99.9
    digits.pop_back();
    --decimals;
  }
  if (decimals > 6) throw UsageError("a percentile has at most 6 decimals (got '" + text + "')");
  PercentileSpec p;
  p.num = static_cast<std::int32_t>(std::stoll(digits.empty() ? "0" : digits));
  p.den = 100;
  for (int k = 0; k < decimals; ++k) p.den *= 10;
  // The label: the value as written, without leading or trailing zeros.
  std::string whole = digits.substr(0, digits.size() - static_cast<std::size_t>(decimals));
  whole.erase(0, std::min(whole.find_first_not_of('0'), whole.size()));
  std::string label = whole.empty() ? "0" : whole;
  if (decimals > 0) label += "." + digits.substr(digits.size() - static_cast<std::size_t>(decimals));
  p.label = label;
  return p;
}

std::vector<PercentileSpec> default_percentiles() {
  std::vector<PercentileSpec> out;
  for (const char* t : {"50", "90", "95", "99", "99.9"}) out.push_back(parse_percentile(t));
  return out;
}

LabelledPercentiles labelled(const std::vector<PercentileSpec>& ps, const std::vector<double>& values) {
  LabelledPercentiles out;
  for (std::size_t k = 0; k < ps.size(); ++k) out.push_back({ps[k].label, values[k]});
  return out;
}

namespace {

// Bins of a histogram: 4096, but 65536 in the first pass over the whole range (the
// exponent of |e| and 5 bits of it), which leaves most quantiles in a bin small enough to
// gather.
constexpr int kBinBits = 12, kFirstBinBits = 16;

std::uint64_t key_of(double e) {
  const double a = std::fabs(e);
  std::uint64_t k;
  std::memcpy(&k, &a, 8);
  return k;  // monotone in |e| for non-negative doubles (NaN above +inf)
}

double value_of(std::uint64_t k) {
  double v;
  std::memcpy(&v, &k, 8);
  return v;
}

// den C >= num W, exactly.
bool reaches(const ExactSum& c, const PercentileSpec& p, const ExactSum& w) {
  ExactSum d = c.scaled(p.den);
  d += w.scaled(-p.num);
  return d.value() >= 0;
}

// The same, with a double approximation `approx` of C (relative error below 1e-7, which
// sums of fewer than 10^9 positive terms keep) deciding the clear cases: the exact test
// only near the target.
bool reaches(const ExactSum& c, double approx, double target, const PercentileSpec& p, const ExactSum& w) {
  if (approx < target * (1 - 1e-6)) return false;
  return reaches(c, p, w);
}

// A key range [lo, hi] that some quantiles are known to fall in, with the exact weight of
// the samples below it (`below`, summed by the pass over the range), and what the pass
// gathers of it. A range's histogram sums its bins' weights in
// double, which decides the bin of a quantile unless it lies within their rounding of a
// bin's edge; the bins that rounding leaves in doubt make a range whose histogram is
// summed exactly (`exact`).
struct Range {
  std::uint64_t lo = 0, hi = std::numeric_limits<std::uint64_t>::max();
  ExactSum below;
  bool exact = false;
  int bits = kBinBits;  // of the histogram
  std::uint64_t count = 0;  // samples in the range (known after the pass that made it)
  bool gather = false;
  int shift = 0;  // histogram: bin = (key - lo) >> shift
  std::vector<std::uint64_t> counts;
  std::vector<double> sums;         // !exact
  std::vector<ExactSum> exact_sums;  // exact
  std::vector<std::pair<std::uint64_t, double>> samples;  // gathered (key, w)
};

int shift_for(std::uint64_t lo, std::uint64_t hi, int bin_bits) {
  const std::uint64_t width = hi - lo;  // + 1, which may overflow
  int bits = 64;
  while (bits > 0 && !(width >> (bits - 1))) --bits;
  return std::max(0, bits - bin_bits);
}

// The range of bins [b0, b1] of r.
Range sub_range(const Range& r, std::size_t b0, std::size_t b1) {
  Range nr;
  nr.lo = r.lo + (static_cast<std::uint64_t>(b0) << r.shift);
  const std::uint64_t last = r.lo + (static_cast<std::uint64_t>(b1) << r.shift);
  nr.hi = std::min(r.hi, last + ((std::uint64_t(1) << r.shift) - 1));
  for (std::size_t b = b0; b <= b1; ++b) nr.count += r.counts[b];
  return nr;
}

// The last bin with samples (every range has one).
std::size_t last_bin(const Range& r) {
  std::size_t b = r.counts.size();
  while (b > 1 && r.counts[b - 1] == 0) --b;
  return b - 1;
}

// A quantile in a gathered range: the smallest key whose cumulative weight reaches it.
double gathered_value(Range& r, const PercentileSpec& p, double target, const ExactSum& total) {
  std::sort(r.samples.begin(), r.samples.end());
  ExactSum c = r.below;
  double approx = c.value();
  for (std::size_t i = 0; i < r.samples.size();) {
    std::size_t j = i;
    for (; j < r.samples.size() && r.samples[j].first == r.samples[i].first; ++j) {
      c.add(r.samples[j].second);
      approx += r.samples[j].second;
    }
    if (reaches(c, approx, target, p, total)) return value_of(r.samples[i].first);
    i = j;
  }
  return value_of(r.samples.empty() ? r.lo : r.samples.back().first);
}

// The bin of an exactly summed histogram that a quantile falls in.
Range exact_bin(const Range& r, const PercentileSpec& p, double target, const ExactSum& total) {
  ExactSum c = r.below;
  double approx = c.value();
  std::size_t b = 0;
  for (; b < r.counts.size(); ++b) {
    if (r.counts[b] == 0) continue;
    const double with_approx = approx + r.exact_sums[b].value();
    if (with_approx < target * (1 - 1e-6)) {  // clearly not yet (see reaches)
      c += r.exact_sums[b];
      approx = with_approx;
      continue;
    }
    ExactSum with = c;
    with += r.exact_sums[b];
    if (reaches(with, p, total)) break;
    c = with;
    approx = with_approx;
  }
  if (b == r.counts.size()) b = last_bin(r);  // (only by a NaN weight): the largest value
  return sub_range(r, b, b);
}

// The bins of a histogram summed in double that a quantile may fall in. Positive weights:
// each bin's sum, and each prefix of them from `below`'s rounded value, is within a
// relative gamma(m) = m u / (1 - m u) of its exact value (m: the terms added, u = 2^-53;
// twice that is taken, with the rounding of the comparisons' products),
// and the target num/den x total within 3u of its own. The first bin whose prefix may
// reach the target and the first whose prefix surely does bound the quantile's; when they
// differ (a target within rounding of a bin's edge, as with equal weights), the next pass
// sums them exactly.
Range double_bins(const Range& r, double target, std::size_t parts) {
  constexpr double u = 0x1p-53;
  // (Each process's bin sums are added once more to the others': parts - 1 roundings.)
  const double m = static_cast<double>(r.count + r.counts.size() + 2 + (parts - 1)) * u;
  const double g = 2 * m / (1 - m), t_lo = target * (1 - 3 * u) * (1 - u), t_hi = target * (1 + 3 * u) * (1 + u);
  double prefix = r.below.value();
  std::size_t b_min = r.counts.size(), b_max = r.counts.size();
  for (std::size_t b = 0; b < r.counts.size() && b_max == r.counts.size(); ++b) {
    if (r.counts[b] == 0) continue;
    prefix += r.sums[b];
    if (b_min == r.counts.size() && prefix * (1 + g) * (1 + u) >= t_lo) b_min = b;
    if (prefix * (1 - g) * (1 - u) >= t_hi) b_max = b;
  }
  // None that may (only by a NaN weight): the largest value; none that surely does: up to
  // the last bin.
  if (b_min == r.counts.size()) b_min = b_max = last_bin(r);
  if (b_max == r.counts.size()) b_max = last_bin(r);
  Range nr = sub_range(r, b_min, b_max);
  nr.exact = b_min != b_max;
  return nr;
}

// A pass's findings as bytes, for the other processes (PassExchange), and their sum.
class PassBytes {
public:
  void put(const void* p, std::size_t n) { s_.append(static_cast<const char*>(p), n); }
  template <class T>
  void put(const T& v) {
    put(&v, sizeof v);
  }
  void put_sum(const ExactSum& e) { put(e.state()); }
  const std::string& str() const { return s_; }

  explicit PassBytes(const std::string* in = nullptr) : in_(in) {}
  template <class T>
  T get() {
    T v;
    if (at_ + sizeof v > in_->size()) throw InternalError("a process's percentile pass is short");
    std::memcpy(&v, in_->data() + at_, sizeof v);
    at_ += sizeof v;
    return v;
  }
  ExactSum get_sum() { return ExactSum::from_state(get<std::array<std::int64_t, ExactSum::kStateWords>>()); }

private:
  std::string s_;
  const std::string* in_;
  std::size_t at_ = 0;
};

void put_pass(PassBytes& b, bool first, const ExactSum& total, std::uint64_t n, const std::vector<ExactSum>& segments,
              const std::vector<Range>& ranges) {
  if (first) {
    b.put_sum(total);
    b.put(n);
  }
  for (const ExactSum& e : segments) b.put_sum(e);
  for (const Range& r : ranges) {
    b.put(r.count);
    if (r.gather) {
      b.put(static_cast<std::uint64_t>(r.samples.size()));
      for (const auto& [k, w] : r.samples) {
        b.put(k);
        b.put(w);
      }
      continue;
    }
    b.put(r.counts.data(), r.counts.size() * sizeof r.counts[0]);
    if (r.exact)
      for (const ExactSum& e : r.exact_sums) b.put_sum(e);
    else
      b.put(r.sums.data(), r.sums.size() * sizeof r.sums[0]);
  }
}

// The pass's findings over every process: each one's added in rank order to zero, so that
// every process gets the same bits.
void sum_passes(const std::vector<std::string>& all, bool first, ExactSum& total, std::uint64_t& n,
                std::vector<ExactSum>& segments, std::vector<Range>& ranges) {
  if (first) {
    total = ExactSum();
    n = 0;
  }
  for (ExactSum& e : segments) e = ExactSum();
  for (Range& r : ranges) {
    r.count = 0;
    r.samples.clear();
    std::fill(r.counts.begin(), r.counts.end(), 0);
    std::fill(r.sums.begin(), r.sums.end(), 0.0);
    std::fill(r.exact_sums.begin(), r.exact_sums.end(), ExactSum());
  }
  for (const std::string& bytes : all) {
    PassBytes b(&bytes);
    if (first) {
      total += b.get_sum();
      n += b.get<std::uint64_t>();
    }
    for (ExactSum& e : segments) e += b.get_sum();
    for (Range& r : ranges) {
      r.count += b.get<std::uint64_t>();
      if (r.gather) {
        const auto m = b.get<std::uint64_t>();
        for (std::uint64_t i = 0; i < m; ++i) {
          const auto k = b.get<std::uint64_t>();
          r.samples.push_back({k, b.get<double>()});
        }
        continue;
      }
      for (std::uint64_t& c : r.counts) c += b.get<std::uint64_t>();
      if (r.exact)
        for (ExactSum& e : r.exact_sums) e += b.get_sum();
      else
        for (double& d : r.sums) d += b.get<double>();
    }
  }
}

// One thread's share of a pass: the samples of the blocks it took, summed as the pass sums
// them all. The parts are added into the pass's figures afterwards in no set order: the
// counts and the exact sums are the same in any order, and a bin's double sum stays within
// the rounding bound that double_bins allows (a sum of k positive terms in any order, the
// parts' partial sums included, is within gamma(k - 1) of its exact value: Higham, Accuracy
// and Stability, 4.2), so the quantiles are the same bits; only which bins a later pass
// sums exactly may differ.
constexpr std::size_t kPassGrain = 4096;

struct PassPart {
  ExactSum total;
  std::uint64_t n = 0;
  std::vector<ExactSum> segments;
  std::vector<Range> ranges;  // the pass's ranges, their histograms still empty

  PassPart(std::size_t segs, const std::vector<Range>& pass_ranges) : segments(segs), ranges(pass_ranges) {}

  void add(const double* e, const double* w, std::size_t i0, std::size_t i1, bool first,
           const std::vector<std::uint64_t>& los) {
    for (std::size_t i = i0; i < i1; ++i) {
      const std::uint64_t k = key_of(e[i]);
      if (first) {
        total.add_nonnegative(w[i]);
        ++n;
      }
      std::size_t j = 0;  // (without a branch: the keys are in no order)
      for (std::uint64_t lo : los) j += k >= lo;
      if (j < los.size()) segments[j].add_nonnegative(w[i]);
      for (Range& r : ranges) {
        if (k < r.lo || k > r.hi) continue;
        ++r.count;
        if (r.gather) {
          r.samples.push_back({k, w[i]});
        } else {
          const std::size_t b = static_cast<std::size_t>((k - r.lo) >> r.shift);
          ++r.counts[b];
          if (r.exact) r.exact_sums[b].add(w[i]);
          else r.sums[b] += w[i];
        }
      }
    }
  }

  // Adds this part into the pass's figures; its gathered samples are freed as they are
  // copied (into room reserved for all: the pages touched stay those of the samples).
  void into(bool first, ExactSum& all_total, std::uint64_t& all_n, std::vector<ExactSum>& all_segments,
            std::vector<Range>& all_ranges) {
    if (first) {
      all_total += total;
      all_n += n;
    }
    for (std::size_t j = 0; j < segments.size(); ++j) all_segments[j] += segments[j];
    for (std::size_t q = 0; q < all_ranges.size(); ++q) {
      Range& r = all_ranges[q];
      Range& o = ranges[q];
      r.count += o.count;
      if (r.gather) {
        r.samples.insert(r.samples.end(), o.samples.begin(), o.samples.end());
        std::vector<std::pair<std::uint64_t, double>>().swap(o.samples);
        continue;
      }
      for (std::size_t b = 0; b < r.counts.size(); ++b) r.counts[b] += o.counts[b];
      if (r.exact)
        for (std::size_t b = 0; b < r.counts.size(); ++b) r.exact_sums[b] += o.exact_sums[b];
      else
        for (std::size_t b = 0; b < r.counts.size(); ++b) r.sums[b] += o.sums[b];
    }
  }
};

}  // namespace

std::vector<double> exact_percentiles(const SamplePass& pass, const std::vector<PercentileSpec>& ps,
                                      std::size_t gather_limit, const PassExchange& exchange) {
  std::vector<double> out(ps.size(), std::numeric_limits<double>::quiet_NaN());
  if (ps.empty()) return out;
  ExactSum total;
  std::uint64_t n = 0;
  // Every quantile starts in the whole range (keys of |e|: the sign bit is 0); requests in
  // the same range share it.
  std::vector<Range> ranges(1);
  ranges[0].hi = std::numeric_limits<std::uint64_t>::max() >> 1;
  ranges[0].count = std::numeric_limits<std::uint64_t>::max();  // unknown before the first pass
  ranges[0].bits = kFirstBinBits;
  std::vector<int> where(ps.size(), 0);  // each request's range, -1 when decided
  bool first = true;
  while (true) {
    // The weight below each range, from one exact sum per segment between the ranges'
    // distinct lower ends: one addition a sample, whatever the number of ranges.
    std::vector<std::uint64_t> los;
    for (Range& r : ranges) {
      r.gather = r.count <= gather_limit;
      r.shift = shift_for(r.lo, r.hi, r.bits);
      r.count = 0;
      r.below = ExactSum();
      if (!r.gather) {
        r.counts.assign(((r.hi - r.lo) >> r.shift) + 1, 0);
        if (r.exact) r.exact_sums.assign(r.counts.size(), ExactSum());
        else r.sums.assign(r.counts.size(), 0.0);
      }
      los.push_back(r.lo);
    }
    std::sort(los.begin(), los.end());
    los.erase(std::unique(los.begin(), los.end()), los.end());
    std::vector<ExactSum> segments(los.size());  // segment j: keys in [los[j-1], los[j])
    tbb::enumerable_thread_specific<PassPart> partials([&] { return PassPart(los.size(), ranges); });
    pass([&](const double* e, const double* w, std::size_t m) {
      tbb::parallel_for(tbb::blocked_range<std::size_t>(0, m, kPassGrain), [&](const tbb::blocked_range<std::size_t>& b) {
        partials.local().add(e, w, b.begin(), b.end(), first, los);
      });
    });
    for (std::size_t q = 0; q < ranges.size(); ++q) {
      std::size_t gathered = 0;
      for (const PassPart& part : partials) gathered += part.ranges[q].samples.size();
      ranges[q].samples.reserve(gathered);
    }
    for (PassPart& part : partials) part.into(first, total, n, segments, ranges);
    std::size_t parts = 1;
    if (exchange) {
      PassBytes mine;
      put_pass(mine, first, total, n, segments, ranges);
      const std::vector<std::string> all = exchange(mine.str());
      parts = all.size();
      sum_passes(all, first, total, n, segments, ranges);
    }
    for (std::size_t j = 1; j < segments.size(); ++j) segments[j] += segments[j - 1];
    for (Range& r : ranges) r.below = segments[std::lower_bound(los.begin(), los.end(), r.lo) - los.begin()];
    first = false;
    if (n == 0) return out;
    // Each request: decided in its range (gathered, or a bin of one value), or narrowed to
    // a bin or a few.
    std::vector<Range> next;
    std::vector<int> next_where(ps.size(), -1);
    for (std::size_t q = 0; q < ps.size(); ++q) {
      if (where[q] < 0) continue;
      Range& r = ranges[static_cast<std::size_t>(where[q])];
      const double target = static_cast<double>(ps[q].num) / ps[q].den * total.value();
      if (r.gather) {
        out[q] = gathered_value(r, ps[q], target, total);
        continue;
      }
      Range nr = r.exact ? exact_bin(r, ps[q], target, total) : double_bins(r, target, parts);
      if (nr.lo == nr.hi) {  // one value
        out[q] = value_of(nr.lo);
        continue;
      }
      int found = -1;
      for (std::size_t k = 0; k < next.size(); ++k)
        if (next[k].lo == nr.lo && next[k].hi == nr.hi && next[k].exact == nr.exact)
          found = static_cast<int>(k);
      if (found < 0) {
        found = static_cast<int>(next.size());
        next.push_back(std::move(nr));
      }
      next_where[q] = found;
    }
    if (next.empty()) return out;
    ranges = std::move(next);
    where = next_where;
  }
}

}  // namespace metro
