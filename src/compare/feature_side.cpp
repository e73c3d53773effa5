#include "metro/compare/feature_side.h"

#include <oneapi/tbb/enumerable_thread_specific.h>
#include <oneapi/tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

#include "metro/accumulate/exact_sum.h"
#include "metro/core/error.h"
#include "metro/core/memory_budget.h"
#include "metro/index/segment_index.h"
#include "metro/ingest/feature_edges.h"

namespace metro {

void FeatureStats::to_words(double w[kWords]) const {
  const double none = NAN;
  const double v[kWords] = {double(edges),         double(other_edges),   double(samples),        double(samples_matched),
                            length,                matched_length,        unmatched_length,       max.value_or(none),
                            mean.value_or(none),   rms.value_or(none),    mean_angle.value_or(none)};
  std::copy(v, v + kWords, w);
}

FeatureStats FeatureStats::from_words(const double w[kWords]) {
  FeatureStats f;
  f.edges = static_cast<std::uint64_t>(w[0]);
  f.other_edges = static_cast<std::uint64_t>(w[1]);
  f.samples = static_cast<std::uint64_t>(w[2]);
  f.samples_matched = static_cast<std::uint64_t>(w[3]);
  f.length = w[4];
  f.matched_length = w[5];
  f.unmatched_length = w[6];
  auto opt = [](double x) { return std::isnan(x) ? std::optional<double>() : std::optional<double>(x); };
  f.max = opt(w[7]);
  f.mean = opt(w[8]);
  f.rms = opt(w[9]);
  f.mean_angle = opt(w[10]);
  return f;
}

namespace {

// What the threads add up: exact sums, so that the figures do not depend on them.
struct FeatureSums {
  ExactSum length, matched, unmatched, wd, wd2, wangle;
  std::uint64_t matched_samples = 0;
  double max = 0;
  void add(const FeatureSums& o) {
    length.add(o.length);
    matched.add(o.matched);
    unmatched.add(o.unmatched);
    wd.add(o.wd);
    wd2.add(o.wd2);
    wangle.add(o.wangle);
    matched_samples += o.matched_samples;
    max = std::max(max, o.max);
  }
};

// The angle in degrees between the lines of two edges (0 to 90).
double line_angle(const Vec3& u, const Vec3& v) {
  const double c = std::fabs(dot(u, v)) / (norm(u) * norm(v));
  return std::acos(std::min(1.0, c)) * (180.0 / M_PI);
}

std::uint64_t samples_on(const FeatureSegment& s, double h) {
  const double n = std::ceil(norm(s.b - s.a) / h);
  return n > 1 ? static_cast<std::uint64_t>(n) : 1;
}

// The other mesh's feature edges, in its index, within `memory`.
SegmentIndex other_index(const TriangleStore& other, const FeatureParams& p, TempDir& scratch, const Control& ctl,
                         const char* what) {
  std::vector<FeatureSegment> all;
  for_each_feature_edge(other, p.crease_angle, p.sort_memory, scratch, ctl, [&](const std::vector<FeatureSegment>& b) {
    all.insert(all.end(), b.begin(), b.end());
    if (all.size() * SegmentIndex::kBytesPerSegment > p.index_memory || all.size() >= (std::uint64_t(1) << 32) - 1)
      throw UsageError(std::string(what) + ": --feature-edges: the mesh measured against has more than " +
                       std::to_string(all.size()) + " feature edges, whose index needs " +
                       format_size(all.size() * SegmentIndex::kBytesPerSegment) + ", more than its share " +
                       format_size(p.index_memory) + " of --memory-limit; raise --memory-limit or -a");
  });
  return SegmentIndex(std::move(all));
}

}  // namespace

FeatureStats feature_side(const TriangleStore& pivot, const TriangleStore& other, const FeatureParams& p,
                          TempDir& scratch, const Control& ctl, const char* what,
                          const std::function<void(const FeatureRows&)>& rows) {
  ctl.begin(std::string(what) + ": feature edges", 0, "samples");
  const SegmentIndex index = other_index(other, p, scratch, ctl, what);
  FeatureStats st;
  st.other_edges = index.segments().size();
  const bool any = st.other_edges > 0;
  FeatureSums total;
  FeatureRows out;
  std::vector<std::uint64_t> first;  // each edge's first sample in the block's rows
  tbb::enumerable_thread_specific<FeatureSums> sums;
  st.edges = for_each_feature_edge(pivot, p.crease_angle, p.sort_memory, scratch, ctl,
                                   [&](const std::vector<FeatureSegment>& block) {
    first.assign(1, 0);
    for (const FeatureSegment& s : block) first.push_back(first.back() + samples_on(s, p.h));
    const std::size_t n = first.back();
    out.position.resize(3 * n);
    out.distance.resize(n);
    out.angle.resize(n);
    out.weight.resize(n);
    tbb::parallel_for(std::size_t(0), block.size(), [&](std::size_t e) {
      FeatureSums& t = sums.local();
      const FeatureSegment& s = block[e];
      const std::uint64_t k = first[e + 1] - first[e];
      const Vec3 d = s.b - s.a;
      const double len = norm(d), w = len / static_cast<double>(k);
      t.length.add(len);
      for (std::uint64_t i = 0; i < k; ++i) {
        const std::size_t r = first[e] + i;
        const Vec3 q = s.a + d * ((static_cast<double>(i) + 0.5) / static_cast<double>(k));
        double dist = INFINITY, angle = NAN;
        if (any) {
          const SegmentIndex::Hit hit = index.nearest(q, d);
          const FeatureSegment& o = index.segments()[hit.segment];
          dist = hit.distance;
          angle = line_angle(d, o.b - o.a);
        }
        out.position[3 * r] = static_cast<float>(q.x);
        out.position[3 * r + 1] = static_cast<float>(q.y);
        out.position[3 * r + 2] = static_cast<float>(q.z);
        out.distance[r] = dist;
        out.angle[r] = angle;
        out.weight[r] = w;
        if (any && (!p.max_distance || dist <= *p.max_distance)) {
          t.matched.add(w);
          t.wd.add(w * dist);
          t.wd2.add(w * dist * dist);
          t.wangle.add(w * angle);
          ++t.matched_samples;
          t.max = std::max(t.max, dist);
        } else {
          t.unmatched.add(w);
        }
      }
    });
    st.samples += n;
    if (rows) rows(out);
    ctl.update(st.samples);
    ctl.check();
  });
  for (const FeatureSums& t : sums) total.add(t);
  ctl.end();
  st.length = total.length.value();
  st.matched_length = total.matched.value();
  st.unmatched_length = total.unmatched.value();
  st.samples_matched = total.matched_samples;
  const double w = total.matched.value();
  if (st.samples_matched > 0 && w > 0) {
    st.max = total.max;
    st.mean = total.wd.value() / w;
    st.rms = std::sqrt(total.wd2.value() / w);
    st.mean_angle = total.wangle.value() / w;
  }
  return st;
}

}  // namespace metro
