#include "metro/compare/feature_side.h"

#include <oneapi/tbb/enumerable_thread_specific.h>
#include <oneapi/tbb/parallel_for.h>

#include <malloc.h>

#include <algorithm>
#include <cmath>

#include "metro/accumulate/exact_sum.h"
#include "metro/index/segment_index.h"
#include "metro/ingest/feature_edges.h"
#include "metro/ingest/record_file.h"

namespace metro {

void FeatureStats::to_words(double w[kWords]) const {
  const double none = NAN;
  const double v[kWords] = {double(edges),
                            double(other_edges),
                            double(samples),
                            double(samples_matched),
                            length,
                            matched_length,
                            unmatched_length,
                            max.value_or(none),
                            mean.value_or(none),
                            rms.value_or(none),
                            mean_angle.value_or(none)};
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

std::uint64_t samples_on(const FeatureSegment& s, double h) {
  const double n = std::ceil(norm(s.b - s.a) / h);
  return n > 1 ? static_cast<std::uint64_t>(n) : 1;
}

// A sample of a pivot edge and its nearest edge of the other mesh so far: the least
// (distance, -|cos| with the sample's edge, index) of the edges looked at, as
// SegmentIndex::nearest gives it over one index.
struct FeatureSample {
  Vec3 q, dir;  // the point, its edge's direction
  double w;
  double distance = INFINITY, cos = -1, angle = NAN;
  std::uint64_t segment = ~std::uint64_t(0);
  // The hit of an index whose edges are [first, ...) of the other mesh's; the angle between
  // the two edges' lines (0 to 90 degrees) from the hit's |cos|.
  void take(const SegmentIndex& index, std::uint64_t first) {
    const SegmentIndex::Hit h = index.nearest(q, dir);
    if (h.distance == INFINITY) return;
    const std::uint64_t g = first + h.segment;
    if (h.distance < distance || (h.distance == distance && (h.cos > cos || (h.cos == cos && g < segment)))) {
      distance = h.distance;
      cos = h.cos;
      segment = g;
      angle = std::acos(std::min(1.0, h.cos)) * (180.0 / M_PI);
    }
  }
};

// Samples a located or settled at a time (bounded, whatever the edges' lengths).
constexpr std::size_t kSampleBlock = std::size_t(1) << 14;

// visit() once `out` holds the next samples of a block of pivot edges, in order, at most
// about kSampleBlock at a time (an edge's samples are never split); the edges' lengths
// into `sums`.
template <class Visit>
void sample_edges(const std::vector<FeatureSegment>& block, double h, std::vector<FeatureSample>& out,
                  std::vector<std::uint64_t>& first, tbb::enumerable_thread_specific<FeatureSums>& sums,
                  Visit&& visit) {
  for (std::size_t e0 = 0; e0 < block.size();) {
    first.assign(1, 0);
    std::size_t e1 = e0;
    while (e1 < block.size() && (e1 == e0 || first.back() < kSampleBlock))
      first.push_back(first.back() + samples_on(block[e1++], h));
    out.resize(first.back());
    tbb::parallel_for(e0, e1, [&](std::size_t e) {
      const FeatureSegment& s = block[e];
      const std::uint64_t at = first[e - e0], k = first[e - e0 + 1] - at;
      const Vec3 d = s.b - s.a;
      const double len = norm(d), w = len / static_cast<double>(k);
      sums.local().length.add(len);
      for (std::uint64_t i = 0; i < k; ++i) {
        FeatureSample& x = out[at + i];
        x = FeatureSample();
        x.q = s.a + d * ((static_cast<double>(i) + 0.5) / static_cast<double>(k));
        x.dir = d;
        x.w = w;
      }
    });
    visit();
    e0 = e1;
  }
}

void take_all(std::vector<FeatureSample>& samples, const SegmentIndex& index, std::uint64_t first) {
  tbb::parallel_for(std::size_t(0), samples.size(), [&](std::size_t i) { samples[i].take(index, first); });
}

// Settled samples into their rows and the figures' sums.
void settle(const std::vector<FeatureSample>& samples, const std::optional<double>& max_distance, FeatureRows& out,
            tbb::enumerable_thread_specific<FeatureSums>& sums) {
  const std::size_t n = samples.size();
  out.position.resize(3 * n);
  out.distance.resize(n);
  out.angle.resize(n);
  out.weight.resize(n);
  tbb::parallel_for(std::size_t(0), n, [&](std::size_t r) {
    const FeatureSample& x = samples[r];
    FeatureSums& t = sums.local();
    out.position[3 * r] = static_cast<float>(x.q.x);
    out.position[3 * r + 1] = static_cast<float>(x.q.y);
    out.position[3 * r + 2] = static_cast<float>(x.q.z);
    out.distance[r] = x.distance;
    out.angle[r] = x.angle;
    out.weight[r] = x.w;
    if (x.distance != INFINITY && (!max_distance || x.distance <= *max_distance)) {
      t.matched.add(x.w);
      t.wd.add(x.w * x.distance);
      t.wd2.add(x.w * x.distance * x.distance);
      t.wangle.add(x.w * x.angle);
      ++t.matched_samples;
      t.max = std::max(t.max, x.distance);
    } else {
      t.unmatched.add(x.w);
    }
  });
}

// visit(block) for the feature edges of `store`, from `cache` if an earlier side left them
// there (the same edges in the same blocks), else found, and kept there if `cache` names a
// file (whole or not at all: renamed into place when complete). Returns their count.
std::uint64_t edges_of(const TriangleStore& store, const std::string& cache, const FeatureParams& p, TempDir& scratch,
                       const Control& ctl, const std::function<void(const std::vector<FeatureSegment>&)>& visit) {
  if (!cache.empty() && file_exists(cache)) {
    RecordReader<FeatureSegment> r(cache, kFeatureBlock * sizeof(FeatureSegment));
    std::vector<FeatureSegment> b;
    b.reserve(kFeatureBlock);
    std::uint64_t n = 0;
    FeatureSegment e;
    while (r.next(e)) {
      b.push_back(e);
      if (b.size() < kFeatureBlock) continue;
      visit(b);
      n += b.size();
      b.clear();
      ctl.check();
    }
    if (!b.empty()) visit(b);
    return n + b.size();
  }
  RecordWriter<FeatureSegment> w;
  if (!cache.empty()) w.open(cache + ".part", std::size_t(1) << 20);
  const std::uint64_t n = for_each_feature_edge(store, p.crease_angle, p.sort_memory, scratch, ctl,
                                                [&](const std::vector<FeatureSegment>& b) {
                                                  if (!cache.empty()) w.push(b.data(), b.size());
                                                  visit(b);
                                                });
  if (!cache.empty()) {
    w.close();
    rename_file(cache + ".part", cache);
  }
  return n;
}

// The other mesh's feature edges: in memory when their index fits `memory`, else in a
// file (the cache, if there is one), to be indexed a part at a time.
struct OtherEdges {
  std::vector<FeatureSegment> edges;  // in memory
  std::string file;                   // else
  bool own_file = false;              // a temporary file (not the cache)
  std::uint64_t count = 0;
  std::uint64_t part = 0;  // edges a part
};

OtherEdges other_edges(const TriangleStore& other, const FeatureParams& p, TempDir& scratch, const Control& ctl) {
  OtherEdges o;
  o.part = std::max<std::uint64_t>(1024, p.index_memory / SegmentIndex::kBytesPerSegment);
  o.part = std::min<std::uint64_t>(o.part, (std::uint64_t(1) << 32) - 2);
  RecordWriter<FeatureSegment> out;
  bool spilled = false;
  edges_of(other, p.other_cache, p, scratch, ctl, [&](const std::vector<FeatureSegment>& b) {
    o.count += b.size();
    if (!spilled && o.edges.empty()) o.edges.reserve(o.part);  // (pages touched as they fill)
    if (!spilled && o.count <= o.part) {
      o.edges.insert(o.edges.end(), b.begin(), b.end());
      return;
    }
    if (!spilled) {
      spilled = true;
      o.own_file = p.other_cache.empty();
      if (o.own_file) {
        o.file = scratch.unique("feature-edges");
        out.open(o.file, std::size_t(1) << 20);
        out.push(o.edges.data(), o.edges.size());
      }
      std::vector<FeatureSegment>().swap(o.edges);
    }
    if (o.own_file) out.push(b.data(), b.size());
  });
  if (o.own_file) out.close();
  if (spilled && !o.own_file) o.file = p.other_cache;  // (complete now)
  return o;
}

}  // namespace

FeatureStats feature_side(const TriangleStore& pivot, const TriangleStore& other, const FeatureParams& p,
                          TempDir& scratch, const Control& ctl, const char* what,
                          const std::function<void(const FeatureRows&)>& rows) {
  ctl.begin(std::string(what) + ": feature edges", 0, "samples");
  malloc_trim(0);  // (what the side before left to malloc)
  OtherEdges o = other_edges(other, p, scratch, ctl);
  malloc_trim(0);  // (the sort's buffers: the budget is the process's, not malloc's)
  FeatureStats st;
  st.other_edges = o.count;
  tbb::enumerable_thread_specific<FeatureSums> sums;
  std::vector<FeatureSample> samples;
  std::vector<std::uint64_t> first;
  FeatureRows out;
  auto emit = [&] {
    settle(samples, p.max_distance, out, sums);
    if (rows) rows(out);
    ctl.update(st.samples);
    ctl.check();
  };
  if (o.file.empty()) {
    // In memory: each block of pivot edges sampled, located and settled.
    const SegmentIndex index(std::move(o.edges));
    st.edges = edges_of(pivot, p.pivot_cache, p, scratch, ctl, [&](const std::vector<FeatureSegment>& block) {
      sample_edges(block, p.h, samples, first, sums, [&] {
        take_all(samples, index, 0);
        st.samples += samples.size();
        emit();
      });
    });
  } else {
    // Out of core: the pivot's samples to a file, located against each part of the other
    // mesh's edges in turn (a pass over the file each), then settled. The least (distance,
    // -|cos|, index) over the parts is that over all the edges: the same bits as above.
    std::string at = scratch.unique("feature-samples");
    {
      RecordWriter<FeatureSample> w(at, std::size_t(1) << 20);
      st.edges = edges_of(pivot, p.pivot_cache, p, scratch, ctl, [&](const std::vector<FeatureSegment>& block) {
        sample_edges(block, p.h, samples, first, sums, [&] {
          st.samples += samples.size();
          w.push(samples.data(), samples.size());
        });
        ctl.check();
      });
      w.close();
    }
    const RecordFile<FeatureSegment> edges(o.file);
    for (std::uint64_t f0 = 0; f0 < o.count; f0 += o.part) {
      std::vector<FeatureSegment> part(static_cast<std::size_t>(std::min(o.part, o.count - f0)));
      edges.read(f0, part.size(), part.data());
      const SegmentIndex index(std::move(part));
      const std::string next = scratch.unique("feature-samples");
      RecordReader<FeatureSample> r = RecordReader<FeatureSample>::consuming(at, kSampleBlock * sizeof(FeatureSample));
      RecordWriter<FeatureSample> w(next, std::size_t(1) << 20);
      std::size_t n = 0;
      while (const FeatureSample* b = r.next_block(n)) {
        samples.assign(b, b + n);
        take_all(samples, index, f0);
        w.push(samples.data(), samples.size());
        ctl.check();
      }
      w.close();
      remove_tree(at);
      at = next;
      malloc_trim(0);
    }
    if (o.own_file) remove_tree(o.file);
    RecordReader<FeatureSample> r = RecordReader<FeatureSample>::consuming(at, kSampleBlock * sizeof(FeatureSample));
    std::size_t n = 0;
    while (const FeatureSample* b = r.next_block(n)) {
      samples.assign(b, b + n);
      emit();
    }
    remove_tree(at);
  }
  FeatureSums total;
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
