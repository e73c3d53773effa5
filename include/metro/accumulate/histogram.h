#pragma once
// One histogram binning for the run file's stored histogram and `metro query histogram`:
// `bins` bins of equal width over [lo, hi]; a value's bin is floor((e - lo) / width),
// clamped to the first and last (so that hi falls in the last). For lo = 0 and a power of
// two of bins, width = hi / bins is exact, and the bin is the same as trunc(e / hi x bins).

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

namespace metro {

struct HistogramBinning {
  double lo = 0, hi = 0;
  unsigned bins = 1;
  double width = 0;
  HistogramBinning(double lo_, double hi_, unsigned bins_) : lo(lo_), hi(hi_), bins(bins_), width((hi_ - lo_) / bins_) {}
  std::size_t bin(double e) const {
    long b = width > 0 ? static_cast<long>(std::floor((e - lo) / width)) : 0;
    return static_cast<std::size_t>(std::clamp<long>(b, 0, static_cast<long>(bins) - 1));
  }
  // The lower edge of bin i; edge(bins) = hi.
  double edge(unsigned i) const { return i == bins ? hi : lo + width * i; }
};

// A side's histogram as the run file stores it: counts and exact sums of the weights.
struct Histogram {
  double lo = 0, hi = 0;
  std::vector<std::uint64_t> counts;
  std::vector<double> area;
};

}  // namespace metro
