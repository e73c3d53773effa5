#include "metro/accumulate/percentiles.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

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

constexpr int kBinBits = 12;  // 4096 bins a histogram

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
// the samples below it, and what the next pass gathers of it.
struct Range {
  std::uint64_t lo = 0, hi = std::numeric_limits<std::uint64_t>::max();
  ExactSum below;
  std::uint64_t count = 0;  // samples in the range (known after the pass that made it)
  bool gather = false;
  int shift = 0;  // histogram: bin = (key - lo) >> shift
  std::vector<std::uint64_t> counts;
  std::vector<ExactSum> sums;
  std::vector<std::pair<std::uint64_t, double>> samples;  // gathered (key, w)
};

int shift_for(std::uint64_t lo, std::uint64_t hi) {
  const std::uint64_t width = hi - lo;  // + 1, which may overflow
  int bits = 64;
  while (bits > 0 && !(width >> (bits - 1))) --bits;
  return std::max(0, bits - kBinBits);
}

}  // namespace

std::vector<double> exact_percentiles(const SamplePass& pass, const std::vector<PercentileSpec>& ps,
                                      std::size_t gather_limit) {
  std::vector<double> out(ps.size(), std::numeric_limits<double>::quiet_NaN());
  if (ps.empty()) return out;
  ExactSum total;
  std::uint64_t n = 0;
  // Every quantile starts in the whole range; requests in the same range share it.
  std::vector<Range> ranges(1);
  ranges[0].count = std::numeric_limits<std::uint64_t>::max();  // unknown before the first pass
  std::vector<int> where(ps.size(), 0);  // each request's range, -1 when decided
  bool first = true;
  while (true) {
    for (Range& r : ranges) {
      r.gather = r.count <= gather_limit;
      r.shift = shift_for(r.lo, r.hi);
      if (!r.gather) {
        r.counts.assign(((r.hi - r.lo) >> r.shift) + 1, 0);
        r.sums.assign(r.counts.size(), ExactSum());
      }
    }
    pass([&](const double* e, const double* w, std::size_t m) {
      for (std::size_t i = 0; i < m; ++i) {
        const std::uint64_t k = key_of(e[i]);
        if (first) {
          total.add(w[i]);
          ++n;
        }
        for (Range& r : ranges) {
          if (k < r.lo || k > r.hi) continue;
          if (r.gather) {
            r.samples.push_back({k, w[i]});
          } else {
            const std::size_t b = static_cast<std::size_t>((k - r.lo) >> r.shift);
            ++r.counts[b];
            r.sums[b].add(w[i]);
          }
        }
      }
    });
    first = false;
    if (n == 0) return out;
    // Each request: decided in its range (gathered, or a bin of one value), or narrowed to
    // a bin.
    std::vector<Range> next;
    std::vector<int> next_where(ps.size(), -1);
    for (std::size_t q = 0; q < ps.size(); ++q) {
      if (where[q] < 0) continue;
      Range& r = ranges[static_cast<std::size_t>(where[q])];
      ExactSum c = r.below;
      double approx = c.value();
      const double target = static_cast<double>(ps[q].num) / ps[q].den * total.value();
      if (r.gather) {
        std::sort(r.samples.begin(), r.samples.end());
        double v = value_of(r.samples.empty() ? r.lo : r.samples.back().first);
        for (std::size_t i = 0; i < r.samples.size();) {
          std::size_t j = i;
          for (; j < r.samples.size() && r.samples[j].first == r.samples[i].first; ++j) {
            c.add(r.samples[j].second);
            approx += r.samples[j].second;
          }
          if (reaches(c, approx, target, ps[q], total)) {
            v = value_of(r.samples[i].first);
            break;
          }
          i = j;
        }
        out[q] = v;
        continue;
      }
      std::size_t b = 0;
      for (; b < r.counts.size(); ++b) {
        if (r.counts[b] == 0) continue;
        const double with_approx = approx + r.sums[b].value();
        if (with_approx < target * (1 - 1e-6)) {  // clearly not yet (see reaches)
          c += r.sums[b];
          approx = with_approx;
          continue;
        }
        ExactSum with = c;
        with += r.sums[b];
        if (reaches(with, ps[q], total)) break;
        c = with;
        approx = with_approx;
      }
      if (b == r.counts.size()) {  // (only by a NaN weight): the largest value
        for (b = r.counts.size(); b-- > 0 && r.counts[b] == 0;) {
        }
      }
      Range nr;
      nr.lo = r.lo + (static_cast<std::uint64_t>(b) << r.shift);
      nr.hi = r.shift >= 64 ? r.hi : std::min(r.hi, nr.lo + ((std::uint64_t(1) << r.shift) - 1));
      nr.below = c;
      nr.count = r.counts[b];
      if (nr.lo == nr.hi) {  // one value
        out[q] = value_of(nr.lo);
        continue;
      }
      int found = -1;
      for (std::size_t k = 0; k < next.size(); ++k)
        if (next[k].lo == nr.lo && next[k].hi == nr.hi) found = static_cast<int>(k);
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
