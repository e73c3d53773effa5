#pragma once
// The per-side accumulators and figures (SPEC.md's SIDE object).
//
// A sample of signed error e' and weight w falls in one class: positive (e' > 0), negative
// (e' < 0) or zero (e = 0, "neither positive nor negative"). Per class the accumulator
// keeps the count, the exact sums of w, |e| w and e^2 w (ExactSum: each total is the
// correctly rounded exact sum of the per-sample products fl(|e| w) and fl(fl(e e) w)), and
// the largest |e|. Every figure follows from those, so the same bits come out for any
// order, chunking, thread count or resume:
//   area_sampled = sum w;  mean = sum |e| w / sum w;  rms = sqrt(sum e^2 w / sum w);
//   mean_positive, rms_positive over the positive samples' own weight (likewise negative);
//   max = largest |e|, max_positive = E+, max_negative = E- (a magnitude), 0 when none;
//   volume_positive = sum |e| w over positives, volume_negative likewise (a magnitude),
//   volume_total = V+ + V-.

#include <array>
#include <cmath>
#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "metro/accumulate/exact_sum.h"

namespace metro {

class JsonWriter;

struct SideStats {
  std::uint64_t samples = 0, samples_positive = 0, samples_negative = 0;
  double area_sampled = 0;
  double max = 0, max_positive = 0, max_negative = 0;
  double mean = 0, mean_positive = 0, mean_negative = 0;
  double rms = 0, rms_positive = 0, rms_negative = 0;
  double volume_positive = 0, volume_negative = 0, volume_total = 0;
  std::uint64_t vertices_evaluated = 0;  // pivot vertices whose distance entered the maxima
  // Samples counted apart and left out of every figure (--max-distance, --ignore-boundary):
  // how many and their area; JSON null when the option was not given.
  bool beyond_counted = false, boundary_counted = false;
  std::uint64_t samples_beyond = 0, samples_on_boundary = 0;
  double area_beyond = 0, area_on_boundary = 0;
  std::optional<double> upper;           // certified upper bound of the side's distance (none: --no-bounds)
  // Area-weighted percentiles of |e|, (label, value) in SPEC.md's order (empty: not known,
  // JSON null).
  std::vector<std::pair<std::string, double>> percentiles;

  std::string to_json(int indent = 2) const;
  // The SIDE keys into an open JSON object.
  void write_fields(JsonWriter& j) const;
};

// --verify's result for a side: samples rechecked with Embree, and the largest difference.
struct VerifyResult {
  std::uint64_t samples = 0;
  double max_abs_diff = 0;  // largest |grid distance - Embree distance|, model units
};

// The pivot's vertices evaluated (SPEC.md): how many, and the largest |e| of each class
// (SideAccumulator::Class order: zero, positive, negative).
struct VertexMaxima {
  std::uint64_t evaluated = 0;
  double max[3] = {0, 0, 0};
};

// The samples of a side counted apart (--max-distance, --ignore-boundary): per kind, their
// count and the exact sum of their weights. A sample beyond the distance is counted beyond
// only, wherever its nearest point is.
class ApartSums {
public:
  enum Kind { beyond = 0, boundary = 1 };
  // n samples of weight w each (count x w added exactly).
  void add(int kind, std::uint64_t n, double w) {
    if (n == 0) return;
    count_[kind] += n;
    const double c = static_cast<double>(n), p = c * w;
    area_[kind].add(p);
    area_[kind].add(std::fma(c, w, -p));
  }
  void merge(const ApartSums& o) {
    for (int k = 0; k < 2; ++k) {
      count_[k] += o.count_[k];
      area_[k] += o.area_[k];
    }
  }
  std::uint64_t count(int kind) const { return count_[kind]; }
  double area(int kind) const { return area_[kind].value(); }
  // The state as numbers (a run file's chunk table), and back.
  static constexpr int kStateWords = 2 + 2 * ExactSum::kStateWords;
  std::array<std::int64_t, kStateWords> state() const;
  static ApartSums from_state(const std::array<std::int64_t, kStateWords>& s);

private:
  std::uint64_t count_[2] = {0, 0};
  ExactSum area_[2];
};

class SideAccumulator {
public:
  enum Class { zero = 0, positive = 1, negative = 2 };

  // Scan conversion gives every sample the same weight h^2: those are counted, and their
  // exact total (count x h^2, an error-free product) joins the sum of the others at the end.
  // The same exact sum, one ExactSum addition fewer per sample.
  void set_uniform_weight(double w) {
    fold_uniform();
    uniform_ = w;
  }

  void add(double signed_error, double weight) {
    const int k = signed_error > 0 ? positive : (signed_error < 0 ? negative : zero);
    const double e = std::fabs(signed_error);
    ++count_[k];
    if (weight == uniform_) ++uniform_count_[k];
    else w_[k].add(weight);
    if (e == 0) return;  // nothing to add to the sums (a NaN goes on, to make them NaN)
    ew_[k].add_nonnegative(e * weight);
    e2w_[k].add_nonnegative(e * e * weight);
    if (e > max_[k]) max_[k] = e;
  }
  // The n samples of one face, of signed errors e[0, n) and all of weight w: the same
  // figures as add(e[i], w) for each, with the weights' sums added once per face and
  // class (count x w, an error-free product) instead of once per sample.
  void add_face(const double* e, std::size_t n, double w) {
    std::uint64_t c[3] = {0, 0, 0};
    for (std::size_t i = 0; i < n; ++i) {
      const double s = e[i];
      const int k = s > 0 ? positive : (s < 0 ? negative : zero);
      ++c[k];
      const double a = std::fabs(s);
      if (a == 0) continue;  // nothing to add to the sums (a NaN goes on, to make them NaN)
      ew_[k].add_nonnegative(a * w);
      e2w_[k].add_nonnegative(a * a * w);
      if (a > max_[k]) max_[k] = a;
    }
    for (int k = 0; k < 3; ++k) {
      if (!c[k]) continue;
      count_[k] += c[k];
      if (w == uniform_) {
        uniform_count_[k] += c[k];
        continue;
      }
      // c < 2^53 is exact as a double; p + fma(c, w, -p) is the exact product.
      const double cd = static_cast<double>(c[k]), p = cd * w;
      w_[k].add(p);
      w_[k].add(std::fma(cd, w, -p));
    }
  }
  // Points evaluated with no weight (the pivot's vertices, the bound's points): their
  // maxima (per class), nothing else.
  void add_maxima(const double (&m)[3]) {
    for (int k = 0; k < 3; ++k)
      if (m[k] > max_[k]) max_[k] = m[k];
  }
  void add_maxima(const VertexMaxima& v) { add_maxima(v.max); }
  // n samples of one face, of weight w, counted apart (their errors in no figure).
  void add_apart(int kind, std::uint64_t n, double w) { apart_.add(kind, n, w); }
  const ApartSums& apart() const { return apart_; }
  void set_apart(const ApartSums& a) { apart_ = a; }
  void merge(const SideAccumulator& o) {
    apart_.merge(o.apart_);
    if (o.uniform_ != uniform_) {  // different uniform weights: add the other's exactly
      SideAccumulator other = o;
      other.fold_uniform();
      for (int k = 0; k < 3; ++k) w_[k] += other.w_[k];
      for (int k = 0; k < 3; ++k) {
        count_[k] += other.count_[k];
        ew_[k] += other.ew_[k];
        e2w_[k] += other.e2w_[k];
        if (other.max_[k] > max_[k]) max_[k] = other.max_[k];
      }
      return;
    }
    for (int k = 0; k < 3; ++k) {
      count_[k] += o.count_[k];
      uniform_count_[k] += o.uniform_count_[k];
      w_[k] += o.w_[k];
      ew_[k] += o.ew_[k];
      e2w_[k] += o.e2w_[k];
      if (o.max_[k] > max_[k]) max_[k] = o.max_[k];
    }
  }
  std::uint64_t samples() const { return count_[0] + count_[1] + count_[2]; }
  SideStats stats() const;

  // The state as numbers, for a run file's chunk table, and back: 3 counts, 3 maxima and
  // 9 exact sums of ExactSum::kStateWords words each.
  static constexpr int kStateWords = 3 + 3 + 9 * ExactSum::kStateWords + 4;
  std::array<std::int64_t, kStateWords> state() const;
  static SideAccumulator from_state(const std::array<std::int64_t, kStateWords>& s);
  bool operator==(const SideAccumulator& o) const {
    return state() == o.state() && apart_.state() == o.apart_.state();
  }

private:
  // The class's total weight, exactly: the sum of the others plus count x uniform.
  ExactSum weight_total(int k) const;
  // Moves the uniform-weight samples' exact total into the sums.
  void fold_uniform();

  std::uint64_t count_[3] = {0, 0, 0};
  std::uint64_t uniform_count_[3] = {0, 0, 0};
  double uniform_ = 0;
  ExactSum w_[3], ew_[3], e2w_[3];
  double max_[3] = {0, 0, 0};
  ApartSums apart_;  // kept apart from state(): the run file stores it in a table of its own
};

}  // namespace metro
