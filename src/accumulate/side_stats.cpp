#include "metro/accumulate/side_stats.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "metro/core/json.h"

namespace metro {

ExactSum SideAccumulator::weight_total(int k) const {
  ExactSum t = w_[k];
  if (uniform_count_[k]) {
    // count < 2^53 is exact as a double; p + e is the exact product (error-free).
    const double n = static_cast<double>(uniform_count_[k]);
    const double p = n * uniform_;
    t.add(p);
    t.add(std::fma(n, uniform_, -p));
  }
  return t;
}

void SideAccumulator::fold_uniform() {
  for (int k = 0; k < 3; ++k) {
    w_[k] = weight_total(k);
    uniform_count_[k] = 0;
  }
}

SideStats SideAccumulator::stats() const {
  SideStats s;
  s.samples = samples();
  s.samples_positive = count_[positive];
  s.samples_negative = count_[negative];
  auto total = [](const ExactSum* a) {
    ExactSum t;
    for (int k = 0; k < 3; ++k) t += a[k];
    return t.value();
  };
  const ExactSum wk[3] = {weight_total(0), weight_total(1), weight_total(2)};
  const double w = total(wk), ew = total(ew_), e2w = total(e2w_);
  s.area_sampled = w;
  s.max = std::max({max_[0], max_[1], max_[2]});
  s.max_positive = max_[positive];
  s.max_negative = max_[negative];
  auto ratio = [](double a, double b) { return b > 0 ? a / b : 0.0; };
  s.mean = ratio(ew, w);
  s.rms = std::sqrt(ratio(e2w, w));
  const double wp = wk[positive].value(), wn = wk[negative].value();
  s.mean_positive = ratio(ew_[positive].value(), wp);
  s.mean_negative = ratio(ew_[negative].value(), wn);
  s.rms_positive = std::sqrt(ratio(e2w_[positive].value(), wp));
  s.rms_negative = std::sqrt(ratio(e2w_[negative].value(), wn));
  s.volume_positive = ew_[positive].value();
  s.volume_negative = ew_[negative].value();
  ExactSum vt = ew_[positive];
  vt += ew_[negative];
  s.volume_total = vt.value();
  s.samples_beyond = apart_.count(ApartSums::beyond);
  s.area_beyond = apart_.area(ApartSums::beyond);
  s.samples_on_boundary = apart_.count(ApartSums::boundary);
  s.area_on_boundary = apart_.area(ApartSums::boundary);
  return s;
}

std::array<std::int64_t, SideAccumulator::kStateWords> SideAccumulator::state() const {
  std::array<std::int64_t, kStateWords> s{};
  int at = 0;
  for (int k = 0; k < 3; ++k) s[at++] = static_cast<std::int64_t>(count_[k]);
  for (int k = 0; k < 3; ++k) std::memcpy(&s[at++], &max_[k], 8);
  for (const ExactSum* arr : {w_, ew_, e2w_}) {
    for (int k = 0; k < 3; ++k) {
      auto e = arr[k].state();
      for (auto v : e) s[at++] = v;
    }
  }
  for (int k = 0; k < 3; ++k) s[at++] = static_cast<std::int64_t>(uniform_count_[k]);
  std::memcpy(&s[at++], &uniform_, 8);
  return s;
}

SideAccumulator SideAccumulator::from_state(const std::array<std::int64_t, kStateWords>& s) {
  SideAccumulator a;
  int at = 0;
  for (int k = 0; k < 3; ++k) a.count_[k] = static_cast<std::uint64_t>(s[at++]);
  for (int k = 0; k < 3; ++k) std::memcpy(&a.max_[k], &s[at++], 8);
  for (ExactSum* arr : {a.w_, a.ew_, a.e2w_}) {
    for (int k = 0; k < 3; ++k) {
      std::array<std::int64_t, ExactSum::kStateWords> e;
      for (auto& v : e) v = s[at++];
      arr[k] = ExactSum::from_state(e);
    }
  }
  for (int k = 0; k < 3; ++k) a.uniform_count_[k] = static_cast<std::uint64_t>(s[at++]);
  std::memcpy(&a.uniform_, &s[at++], 8);
  return a;
}

std::array<std::int64_t, ApartSums::kStateWords> ApartSums::state() const {
  std::array<std::int64_t, kStateWords> s{};
  int at = 0;
  for (int k = 0; k < 2; ++k) s[at++] = static_cast<std::int64_t>(count_[k]);
  for (int k = 0; k < 2; ++k)
    for (auto v : area_[k].state()) s[at++] = v;
  return s;
}

ApartSums ApartSums::from_state(const std::array<std::int64_t, kStateWords>& s) {
  ApartSums a;
  int at = 0;
  for (int k = 0; k < 2; ++k) a.count_[k] = static_cast<std::uint64_t>(s[at++]);
  for (int k = 0; k < 2; ++k) {
    std::array<std::int64_t, ExactSum::kStateWords> e;
    for (auto& v : e) v = s[at++];
    a.area_[k] = ExactSum::from_state(e);
  }
  return a;
}

std::string SideStats::to_json(int indent) const {
  std::string out;
  JsonWriter j(out, indent);
  j.begin_object();
  write_fields(j);
  j.end_object();
  return out;
}

void SideStats::write_fields(JsonWriter& j) const {
  j.field("samples", samples);
  j.field("samples_positive", samples_positive);
  j.field("samples_negative", samples_negative);
  j.field("area_sampled", area_sampled);
  j.field("max", max);
  j.field("max_positive", max_positive);
  j.field("max_negative", max_negative);
  j.field("mean", mean);
  j.field("mean_positive", mean_positive);
  j.field("mean_negative", mean_negative);
  j.field("rms", rms);
  j.field("rms_positive", rms_positive);
  j.field("rms_negative", rms_negative);
  j.field("volume_positive", volume_positive);
  j.field("volume_negative", volume_negative);
  j.field("volume_total", volume_total);
  j.key("upper");
  if (upper) j.value(*upper);
  else j.null();
  j.field("vertices_evaluated", vertices_evaluated);
  auto counted = [&](bool on, const char* n, std::uint64_t c, const char* a, double area) {
    j.key(n);
    if (on) j.value(c);
    else j.null();
    j.key(a);
    if (on) j.value(area);
    else j.null();
  };
  counted(beyond_counted, "samples_beyond", samples_beyond, "area_beyond", area_beyond);
  counted(boundary_counted, "samples_on_boundary", samples_on_boundary, "area_on_boundary", area_on_boundary);
  j.key("percentiles");
  if (percentiles.empty()) {
    j.null();
  } else {
    j.begin_object();
    for (const auto& [label, v] : percentiles) j.field(label, v);
    j.end_object();
  }
}

}  // namespace metro
