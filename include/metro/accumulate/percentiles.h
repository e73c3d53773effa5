#pragma once
// Exact area-weighted percentiles of |e| (SPEC.md, "Percentiles"): the p-quantile is the
// smallest sample value v with (sum of the weights of the samples with |e| <= v) >= p x
// (total weight), decided in exact arithmetic (ExactSum; p is the decimal the user gave, as
// a fraction), whatever the order of the samples.
//
// Out of core: the samples are read in passes (a run file's columns, or a side's spill),
// never held. The first pass bins |e| by its exponent and 5 bits more (a histogram of
// weight sums in double, keyed by the bits of the double); each later pass narrows every
// quantile to the bin it falls in (4096 sub-bins of its bits, summed exactly where the
// double sums leave the bin in doubt, or, once that bin has few enough samples, the
// samples themselves, sorted), until one value remains. A quantile typically costs two
// passes. docs/algorithms.md, "Percentiles".

#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

namespace metro {

struct PercentileSpec {
  std::string label;          // as the report keys it: "50", "99.9"
  std::int32_t num = 0, den = 1;  // p / 100 as a fraction
};
// "99.9" -> {"99.9", 999, 1000}; UsageError unless 0 <= p <= 100 with at most 6 decimals.
PercentileSpec parse_percentile(const std::string& text);
// 50, 90, 95, 99, 99.9 (SPEC.md's JSON keys).
std::vector<PercentileSpec> default_percentiles();

// A pass over every sample: pass(visit) calls visit(e, w, n) on blocks of signed or
// unsigned errors and their weights, in any order; it may be called several times.
using SamplePass = std::function<void(const std::function<void(const double* e, const double* w, std::size_t n)>&)>;

// Values of `ps` (in their order) labelled as the report keys them.
using LabelledPercentiles = std::vector<std::pair<std::string, double>>;
LabelledPercentiles labelled(const std::vector<PercentileSpec>& ps, const std::vector<double>& values);

// The samples of one set seen by several processes, each passing over its own part
// (docs/distributed.md): exchange(mine) returns every process's bytes, in rank order, the
// same on every process. Empty: the pass sees every sample.
using PassExchange = std::function<std::vector<std::string>(const std::string&)>;

// The quantiles, in the order of `ps` (NaN when there are no samples). `gather_limit`:
// the samples a pass may hold at once (16 bytes each), over all processes with `exchange`.
// With `exchange`, every process gets the same values, those of one pass over all the
// parts' samples.
std::vector<double> exact_percentiles(const SamplePass& pass, const std::vector<PercentileSpec>& ps,
                                      std::size_t gather_limit, const PassExchange& exchange = {});

}  // namespace metro
