#include "metro/compare/side_runner.h"

#include <oneapi/tbb/blocked_range.h>
#include <oneapi/tbb/enumerable_thread_specific.h>
#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/task_arena.h>

#include <malloc.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstring>
#include <future>

#include "compare/face_bounds.h"
#include "compare/sample_filter.h"
#include "compare/value_spill.h"
#include "compare/verify.h"
#include "compare/vertex_pass.h"
#include "metro/core/cluster.h"
#include "metro/core/error.h"
#include "metro/core/timer.h"
#include "metro/index/nearest_index.h"

namespace metro {
namespace {

// The work of a chunk is cut into blocks of at most this many consecutive faces.
constexpr std::size_t kFacesPerBlock = 64;

struct ThreadState {
  std::unique_ptr<NearestIndex::Scratch> scratch;
  SideAccumulator acc;
  std::uint64_t tested = 0;
  SampleBlock block;                  // the block's samples
  std::vector<double> error;          // signed error of each sample
  std::vector<StoredTriangle> faces;  // the block's faces, when the thread reads them from the store
  // With bounds: each sample's nearest face, the centroids of the faces without samples
  // (their errors and nearest faces), and the thread's bounder and figures.
  std::vector<NearestHit> hits;
  PointBatch centroids;
  std::unique_ptr<FaceBounder> bounder;
  BoundStats bounds;
  // Without a run file: every sample's (e, w), for the percentiles.
  bool keep_values = false;
  std::vector<ErrorWeight> values;
  // With a filter (sample_filter.h): each sample's flags, and a face's errors kept.
  std::vector<std::uint8_t> flag;
  std::vector<double> kept;
};

// What one block gives to its chunk's run-file rows.
struct BlockOut {
  SampleColumns samples;
  FaceColumns faces;
  Box3 bounds;
};

// A side's sampling parameters: the lattice spacing and the side's random stream.
SamplingParams sampling_params(const SideSpec& spec, const CompareOptions& o) {
  SamplingParams sp;
  sp.h = spec.h;
  sp.montecarlo = o.montecarlo;
  sp.rng = CounterRng(o.seed, spec.side == Side::forward ? RngStream::sample_forward : RngStream::sample_backward);
  return sp;
}

// The blocks of a chunk of `nf` faces: runs of at most kFacesPerBlock consecutive faces
// (`units`, face ranges), and the order they are taken in. With bricks, a block also ends
// where the brick of the faces' centroids changes, and the blocks are taken brick by
// brick in the index's order, so that each brick is read about once rather than at every
// return of the pivot's Morton curve (whose seams put far-apart faces next to each
// other). No result depends on the blocks: the answers are exact, the accumulators exact
// sums, and the outputs are joined in face order.
void plan_blocks(const NearestIndex& index, const std::vector<StoredTriangle>& tris, std::size_t nf,
                 std::vector<std::pair<std::size_t, std::size_t>>& units, std::vector<std::uint32_t>& order) {
  units.clear();
  order.clear();
  if (index.parts() > 1) {
    std::vector<std::uint64_t> key;
    for (std::size_t f = 0; f < tris.size(); ++f) {
      const StoredTriangle& t = tris[f];
      const std::uint64_t kf = index.locality((t.v[0] + t.v[1] + t.v[2]) / 3.0);
      if (units.empty() || key.back() != kf || units.back().second - units.back().first >= kFacesPerBlock) {
        units.push_back({f, f});
        key.push_back(kf);
      }
      ++units.back().second;
    }
    for (std::size_t b = 0; b < units.size(); ++b) order.push_back(static_cast<std::uint32_t>(b));
    std::stable_sort(order.begin(), order.end(), [&](std::uint32_t x, std::uint32_t y) { return key[x] < key[y]; });
    return;
  }
  for (std::size_t f = 0; f < nf; f += kFacesPerBlock) {
    order.push_back(static_cast<std::uint32_t>(units.size()));
    units.push_back({f, std::min(nf, f + kFacesPerBlock)});
  }
}

// The centroids of the block's faces without samples, located (with the faces' normals
// for the sign) into ts.centroids, in face order.
void locate_centroids(const NearestIndex& index, ThreadState& ts, const StoredTriangle* faces, std::size_t n, SignFrom sign,
                      double tile) {
  const SampleBlock& b = ts.block;
  ts.centroids.clear();
  for (std::size_t f = 0; f < n; ++f) {
    if (b.face_begin[f] != b.face_begin[f + 1]) continue;
    const Triangle& v = faces[f].v;
    ts.centroids.add((v[0] + v[1] + v[2]) / 3.0, b.normals[f]);
  }
  ts.centroids.locate(index, sign, tile, *ts.scratch, ts.tested);
}

// The samples [s0, s1) of one face, of weight w, flagged by the filter into ts.flag: the
// flagged ones counted apart (beyond first), the others' errors into ts.kept.
void filter_face(const NearestIndex& index, ThreadState& ts, const SampleFilter& filter, std::uint32_t s0,
                 std::uint32_t s1, double w) {
  ts.kept.clear();
  std::uint64_t beyond = 0, boundary = 0;
  for (std::uint32_t m = s0; m < s1; ++m) {
    const std::uint8_t f = filter.flags(ts.error[m], ts.hits[m], index, *ts.scratch);
    ts.flag[m] = f;
    if (f & kFlagBeyond) ++beyond;
    else if (f) ++boundary;
    else ts.kept.push_back(ts.error[m]);
  }
  ts.acc.add_apart(ApartSums::beyond, beyond, w);
  ts.acc.add_apart(ApartSums::boundary, boundary, w);
}

// Samples the faces [0, n) of `faces`, locates every sample, accumulates its signed error
// into the thread's accumulator (a face at a time: its samples share one weight) and, with
// `out`, its row and its face's aggregates.
// With bounds (ts.bounder), the faces without samples get their centroid evaluated (an
// evaluated point of the bound, not a sample), and every face its certified bound
// (face_bounds.h), which gives it a row even without samples.
// With an active filter (no bounds then), the samples it flags are counted apart: their
// rows are written, flagged, and they enter neither the figures nor their face's row.
void settle_block_into(const NearestIndex& index, ThreadState& ts, const StoredTriangle* faces, std::size_t n,
                       const SamplingParams& sp, SignFrom sign, double tile, const SampleFilter& filter,
                       BlockOut* out) {
  sample_block(faces, n, sp, ts.block);
  const SampleBlock& b = ts.block;
  ts.error.resize(b.samples.size());
  const bool bounds = ts.bounder != nullptr, filtering = filter.active();
  if (bounds || filtering) ts.hits.resize(b.samples.size());
  if (filtering) ts.flag.assign(b.samples.size(), 0);
  const SampleBlockView view{faces, n, b.samples.data(), b.face_begin.data(), b.normals.data(), !sp.montecarlo, sp.h};
  index.signed_errors(view, sign, tile, *ts.scratch, ts.error.data(), ts.tested,
                      bounds || filtering ? ts.hits.data() : nullptr);
  if (bounds) locate_centroids(index, ts, faces, n, sign, tile);
  std::size_t next_centroid = 0;
  for (std::size_t f = 0; f < n; ++f) {
    const StoredTriangle& t = faces[f];
    const std::uint32_t s0 = b.face_begin[f], s1 = b.face_begin[f + 1];
    FaceBound fb;
    if (bounds) {
      const bool own = s0 != s1;
      const std::size_t c = own ? 0 : next_centroid++;
      const PointBatch& cb = ts.centroids;
      if (!own) ts.bounds.add_point(cb.error[c]);
      fb = ts.bounder->bound(t, b.normals[f], own ? b.samples.data() + s0 : &cb.points[c],
                             own ? ts.error.data() + s0 : &cb.error[c], own ? ts.hits.data() + s0 : &cb.hits[c],
                             own ? s1 - s0 : 1, ts.bounds, ts.tested);
      ts.bounds.upper = std::max(ts.bounds.upper, fb.upper);
    }
    if (s0 == s1) {
      if (bounds && out) out->faces.add(t.face, 0, 0, fb.lower, 0, fb.upper);
      continue;
    }
    const double w = b.samples[s0].weight;  // one weight a face
    if (filtering) {
      filter_face(index, ts, filter, s0, s1, w);
      if (!ts.kept.empty()) ts.acc.add_face(ts.kept.data(), ts.kept.size(), w);
      if (ts.keep_values)
        for (double e : ts.kept) ts.values.push_back({e, w});
    } else {
      ts.acc.add_face(ts.error.data() + s0, s1 - s0, w);
      if (ts.keep_values)
        for (std::uint32_t m = s0; m < s1; ++m) ts.values.push_back({ts.error[m], b.samples[m].weight});
    }
    if (!out) continue;
    double sum = 0, wsum = 0, emax = 0;
    std::uint32_t counted = 0;
    SampleColumns& c = out->samples;
    for (std::uint32_t m = s0; m < s1; ++m) {
      const Sample& s = b.samples[m];
      const double se = ts.error[m];
      const double e = std::fabs(se);
      if (filtering) c.flag.push_back(ts.flag[m]);
      if (!filtering || ts.flag[m] == 0) {
        sum += e * s.weight;
        wsum += s.weight;
        emax = std::max(emax, e);
        ++counted;
      }
      c.position.insert(c.position.end(), {static_cast<float>(s.p.x), static_cast<float>(s.p.y), static_cast<float>(s.p.z)});
      c.distance.push_back(se);
      c.face.push_back(t.face);
      c.weight.push_back(s.weight);
      c.raster.insert(c.raster.end(), {s.i, s.j});
      out->bounds.add(s.p);
    }
    if (counted || bounds) out->faces.add(t.face, sum, wsum, bounds ? fb.lower : emax, counted, bounds ? fb.upper : 0.0);
  }
}

// The state of a side's loop: the index, the plan, the threads' states and the chunk
// buffers. Its steps are the member functions; run_side is the loop over chunks.
class SideLoop {
public:
  // Without a sink, `spill` keeps the samples' errors and weights for the percentiles.
  SideLoop(const TriangleStore& pivot, const SideSpec& spec, const CompareOptions& o, ChunkSink* sink,
           const NearestIndex& index, ValueSpill* spill)
      : pivot_(pivot), spec_(spec), o_(o), sink_(sink), spill_(spill), index_(index), sp_(sampling_params(spec, o)),
        uniform_(o.montecarlo ? 0.0 : spec.h * spec.h), filter_(sample_filter(o, spec.diagonal)),
        // Sample groups are tiles of about the other mesh's mean edge length
        // (docs/algorithms.md).
        tile_(index.cell_size() / o.cell_factor),
        // A pivot in memory without bricks is read block by block by the threads: no
        // chunk-sized copy made by one thread while the others wait, and a block's faces
        // stay in the cache from their conversion to their last sample.
        direct_(pivot.in_memory() && index.parts() == 1),
        tls_([this] {
          ThreadState t;
          t.scratch = index_.make_scratch(o_.check_groups);
          t.acc.set_uniform_weight(uniform_);
          if (bounds_) t.bounder = std::make_unique<FaceBounder>(index_, *t.scratch, bp_);
          t.keep_values = spill_ != nullptr;
          return t;
        }) {}

  // The certified bound of every face, with the vertices' maximum as its threshold
  // (before the first chunk).
  void enable_bounds(const VertexMaxima& v) {
    bounds_ = true;
    bp_.tolerance = o_.bound_tolerance / 100.0 * spec_.diagonal;
    bp_.threshold = std::max({v.max[0], v.max[1], v.max[2]});
    // A midpoint (p + q) / 2 in double is within u |p + q| / 2 of the real one on each
    // axis: within 4e-16 of the L1 norm of the largest coordinates, with room to spare.
    double l1 = 0;
    for (int k = 0; k < 3; ++k) l1 += std::max(std::fabs(box_.lo[k]), std::fabs(box_.hi[k]));
    bp_.slack = 4e-16 * l1;
    bp_.sign = o_.sign_from;
    bp_.tile = tile_;
    // A tolerance t below the default 0.01% wants more parts: about sqrt(0.01% / t) more
    // along each line where the nearest reference face changes.
    bp_.nodes_per_point = static_cast<std::uint64_t>(
        std::ceil(64.0 * std::max(1.0, std::sqrt(kDefaultBoundTolerance / o_.bound_tolerance))));
  }

  // The chunks, the sink's plan if it has one (resume), and what was committed before.
  void plan_chunks_and_resume(std::size_t chunk_bytes, const Control& ctl) {
    // (Without a sink the samples' errors and weights are still kept a chunk at a time,
    // for the spill: the plan counts rows for them either way.)
    // Under mpirun, chunks small enough for every rank to have several (whatever the
    // chunks, the figures are the same: sampling is keyed by face, the sums exact). With a
    // run file the sink cuts one process's chunks into such pieces itself (rank_parts.h),
    // so that the file's chunks are one process's.
    const std::uint64_t ranks = static_cast<std::uint64_t>(Cluster::size());
    const std::uint64_t max_faces = ranks > 1 && !sink_ ? rank_chunk_faces(pivot_.size(), ranks) : kChunkMaxFaces;
    ChunkPlan plan = plan_chunks(pivot_, sp_, chunk_bytes, max_faces, true, ctl);
    chunks_ = std::move(plan.ranges);
    small_ = plan.small;
    box_ = plan.box;
    if (sink_) chunks_ = sink_->plan(spec_.side, std::move(chunks_));
    start_ = sink_ ? sink_->committed(spec_.side) : 0;
    total_ = sink_ ? sink_->committed_accumulator(spec_.side) : SideAccumulator();
    bound_total_ = sink_ ? sink_->committed_bounds(spec_.side) : BoundStats();
    total_.set_uniform_weight(uniform_);  // every scan-conversion sample's weight
  }
  const std::vector<ChunkRange>& chunks() const { return chunks_; }
  const SmallFaces& small_faces() const { return small_; }
  const Box3& box() const { return box_; }
  std::uint64_t start() const { return start_; }
  bool direct() const { return direct_; }
  const SamplingParams& sampling() const { return sp_; }

  // Reads chunk k into its buffer (one of two: one computed on while the next is read
  // into the other; reused, so that the pages are touched once for the whole side).
  void read_chunk(std::uint64_t k) {
    pivot_.read(chunks_[k].first, static_cast<std::size_t>(chunks_[k].count), buffer_[k % 2]);
  }

  // Chunk k on all threads: every block settled into the threads' accumulators and, with
  // a sink, into rows.
  void settle_chunk(std::uint64_t k) {
    const std::vector<StoredTriangle>& tris = buffer_[k % 2];
    plan_blocks(index_, tris, static_cast<std::size_t>(chunks_[k].count), units_, order_);
    const std::size_t nblocks = units_.size();
    blocks_.assign(sink_ ? nblocks : 0, BlockOut());
    auto run_blocks = [&](std::size_t i0, std::size_t i1) {
      ThreadState& ts = tls_.local();
      for (std::size_t i = i0; i != i1; ++i) {
        const std::size_t b = order_[i];
        const std::size_t f0 = units_[b].first, f1 = units_[b].second;
        const StoredTriangle* faces;
        if (direct_) {
          pivot_.read(chunks_[k].first + f0, f1 - f0, ts.faces);
          faces = ts.faces.data();
        } else {
          faces = tris.data() + f0;
        }
        settle_block_into(index_, ts, faces, f1 - f0, sp_, o_.sign_from, tile_, filter_, sink_ ? &blocks_[b] : nullptr);
      }
    };
    if (index_.parts() > 1) {
      // One front: every thread takes the next few blocks of the order, so that all of
      // them work in the same bricks at a time.
      std::atomic<std::size_t> front{0};
      tbb::parallel_for(0, tbb::this_task_arena::max_concurrency(), [&](int) {
        for (std::size_t i0; (i0 = front.fetch_add(4)) < nblocks;) run_blocks(i0, std::min(nblocks, i0 + 4));
      });
    } else {
      tbb::parallel_for(tbb::blocked_range<std::size_t>(0, nblocks, 1),
                        [&](const tbb::blocked_range<std::size_t>& r) { run_blocks(r.begin(), r.end()); });
    }
  }

  // Chunk k's accumulator from the threads' (which start again), added to the side's
  // total, and with a sink its rows joined in face order and written.
  void gather_and_commit(std::uint64_t k, std::uint64_t& faces_tested) {
    ChunkSamples chunk;
    chunk.side = spec_.side;
    chunk.index = k;
    chunk.range = chunks_[k];
    chunk.accumulator.set_uniform_weight(uniform_);
    for (ThreadState& ts : tls_) {
      chunk.accumulator.merge(ts.acc);
      ts.acc = SideAccumulator();
      ts.acc.set_uniform_weight(uniform_);
      faces_tested += ts.tested;
      ts.tested = 0;
      chunk.certified.merge(ts.bounds);
      ts.bounds = BoundStats();
      if (spill_) {
        spill_->append(ts.values);
        ts.values.clear();
      }
    }
    total_.merge(chunk.accumulator);
    bound_total_.merge(chunk.certified);
    if (!sink_) return;
    for (BlockOut& b : blocks_) {
      chunk.samples.append(b.samples);
      chunk.faces.append(b.faces);
      chunk.bounds.add(b.bounds);
    }
    blocks_.clear();
    sink_->write(std::move(chunk));
  }

  // Under mpirun (docs/distributed.md): every rank's chunks' figures, added in rank order
  // to zero on every rank, so that all of them hold what one process would have summed
  // (exact sums, maxima and counts: the order of the terms does not matter), and the
  // faces tested and bricks loaded over all of them.
  void merge_ranks(std::uint64_t& faces_tested, std::uint64_t& brick_loads) {
    if (!Cluster::many()) return;
    std::string mine;
    const auto acc = total_.state();
    const auto apart = total_.apart().state();
    double bounds[BoundStats::kStateWords];
    bound_total_.to_state(bounds);
    const std::uint64_t counts[2] = {faces_tested, brick_loads};
    mine.append(reinterpret_cast<const char*>(acc.data()), sizeof acc);
    mine.append(reinterpret_cast<const char*>(apart.data()), sizeof apart);
    mine.append(reinterpret_cast<const char*>(bounds), sizeof bounds);
    mine.append(reinterpret_cast<const char*>(counts), sizeof counts);
    total_ = SideAccumulator();
    total_.set_uniform_weight(uniform_);
    bound_total_ = BoundStats();
    faces_tested = brick_loads = 0;
    for (const std::string& r : Cluster::allgather(mine, Exchange::sums)) {
      if (r.size() != mine.size()) throw InternalError("a rank's side figures have the wrong size");
      std::array<std::int64_t, SideAccumulator::kStateWords> a;
      std::array<std::int64_t, ApartSums::kStateWords> ap;
      std::uint64_t c[2];
      const char* at = r.data();
      std::memcpy(a.data(), at, sizeof a);
      std::memcpy(ap.data(), at += sizeof a, sizeof ap);
      std::memcpy(bounds, at += sizeof ap, sizeof bounds);
      std::memcpy(c, at += sizeof bounds, sizeof c);
      SideAccumulator part = SideAccumulator::from_state(a);
      part.set_apart(ApartSums::from_state(ap));
      total_.merge(part);
      bound_total_.merge(BoundStats::from_state(bounds));
      faces_tested += c[0];
      brick_loads += c[1];
    }
  }

  const SideAccumulator& total() const { return total_; }
  // After the last chunk: the threads' states (their index scratch, with the bricks they
  // pin) and the chunk buffers go, before the vertex pass takes its share.
  void release() {
    tls_.clear();
    for (auto& b : buffer_) std::vector<StoredTriangle>().swap(b);
    std::vector<BlockOut>().swap(blocks_);
  }
  void add_vertices(const VertexMaxima& v) { total_.add_maxima(v); }
  // The bound's figures; its evaluated points into the maxima.
  BoundStats finish_bounds() {
    total_.add_maxima(bound_total_.max);
    return bound_total_;
  }
  double tile() const { return tile_; }

private:
  const TriangleStore& pivot_;
  const SideSpec& spec_;
  const CompareOptions& o_;
  ChunkSink* sink_;
  ValueSpill* spill_;
  const NearestIndex& index_;
  const SamplingParams sp_;
  const double uniform_;
  const SampleFilter filter_;
  const double tile_;
  const bool direct_;
  tbb::enumerable_thread_specific<ThreadState> tls_;
  std::vector<ChunkRange> chunks_;
  SmallFaces small_;
  Box3 box_;
  std::uint64_t start_ = 0;
  SideAccumulator total_;
  bool bounds_ = false;
  BoundParams bp_;
  BoundStats bound_total_;
  std::vector<StoredTriangle> buffer_[2];
  std::vector<std::pair<std::size_t, std::size_t>> units_;  // the blocks of a chunk: face ranges
  std::vector<std::uint32_t> order_;                         // the order they are taken in
  std::vector<BlockOut> blocks_;
};

// Under mpirun each rank located its share of the vertices (evaluate_vertices): the
// maxima of them all, on every rank. (Every rank counted every vertex.)
VertexMaxima merge_rank_maxima(VertexMaxima v) {
  if (!Cluster::many()) return v;
  const std::string mine(reinterpret_cast<const char*>(v.max), sizeof v.max);
  for (const std::string& r : Cluster::allgather(mine, Exchange::vertices)) {
    double m[3];
    if (r.size() != sizeof m) throw InternalError("a rank's vertex maxima have the wrong size");
    std::memcpy(m, r.data(), sizeof m);
    for (int k = 0; k < 3; ++k) v.max[k] = std::max(v.max[k], m[k]);
  }
  return v;
}

// The other mesh's index within its share of the budget.
std::unique_ptr<NearestIndex> build_index(const TriangleStore& other, const CompareOptions& o, const MemoryPlan& plan,
                                          TempDir& scratch, const Control& ctl, const char* what) {
  ctl.begin(std::string(what) + ": building the index", 0, "faces");
  std::unique_ptr<NearestIndex> index = make_index(other, o.cell_factor, plan.index, scratch, ctl);
  ctl.end();
  malloc_trim(0);  // the build's temporaries
  return index;
}

}  // namespace

namespace {

// SPEC.md's percentiles of a side (50, 90, 95, 99, 99.9), from passes over the samples a
// run without a run file kept, as labelled values; `memory` bounds what a pass gathers.
// Samples kept in memory: another histogram pass is cheaper than sorting a large bin, so
// only small bins (2^15 samples) are gathered and sorted.
// Under mpirun each rank's spill holds its chunks' samples, and the passes' findings are
// exchanged (the gather limit is then over all ranks, as one process's would be).
LabelledPercentiles side_percentiles(ValueSpill& spill, std::size_t memory, const Control& ctl, const char* what) {
  ctl.begin(std::string(what) + ": percentiles", 0, "");
  const std::vector<PercentileSpec> ps = default_percentiles();
  const bool in_memory = !Cluster::any(!spill.in_memory());
  const std::size_t gather =
      in_memory ? std::size_t(1) << 15 : std::max<std::size_t>(memory / 16, std::size_t(1) << 16);
  PassExchange exchange;
  if (Cluster::many()) exchange = [](const std::string& mine) { return Cluster::allgather(mine, Exchange::percentiles); };
  const std::vector<double> v = exact_percentiles(spill.pass(), ps, gather, exchange);
  ctl.end();
  return labelled(ps, v);
}

}  // namespace

SideResult run_side(const TriangleStore& pivot, const TriangleStore& other, const SideSpec& spec,
                    const CompareOptions& o, const MemoryPlan& plan, TempDir& scratch, const Control& ctl,
                    ChunkSink* sink) {
  SideResult res;
  res.h = spec.h;
  res.step = spec.step_percent();
  const Stopwatch clock;
  const char* what = side_name(spec.side);
  const std::unique_ptr<NearestIndex> index = build_index(other, o, plan, scratch, ctl, what);
  res.index_seconds = clock.seconds();
  res.cell_size = index->cell_size();
  res.bricks = index->parts();

  std::unique_ptr<ValueSpill> spill;
  if (!sink) spill = std::make_unique<ValueSpill>(scratch, plan.chunk);
  SideLoop loop(pivot, spec, o, sink, *index, spill.get());
  loop.plan_chunks_and_resume(plan.chunk, ctl);
  const std::vector<ChunkRange>& chunks = loop.chunks();
  res.chunks = chunks.size();
  res.small_faces = loop.small_faces();
  // Every pivot vertex, into the maxima, first: their maximum is the bound's threshold. A
  // resume takes them from the run file.
  if (sink) res.vertices = sink->stored_vertices(spec.side);
  if (res.vertices) {
    res.vertex_path = "run file";
  } else {
    const Stopwatch vertex_clock;
    const VertexPassResult v =
        evaluate_vertices(pivot, loop.box(), *index, o.sign_from, loop.tile(),
                          vertex_pass_memory(plan, index->parts() > 1), scratch, ctl, what,
                          sample_filter(o, spec.diagonal));
    res.vertices = merge_rank_maxima(v.maxima);
    res.vertices_seconds = vertex_clock.seconds();
    res.vertex_path = v.path == VertexPath::table ? "table" : (v.path == VertexPath::stream ? "stream" : "sort");
    res.vertex_window = v.window_peak;
    res.vertex_spilled = v.spilled;
    if (sink) sink->store_vertices(spec.side, *res.vertices);
  }
  if (o.bounds) loop.enable_bounds(*res.vertices);
  // The chunks this process settles: all of them alone; under mpirun rank r's share of
  // them, [r C / N, (r + 1) C / N) of the C chunks, consecutive along the pivot's Morton
  // curve so that each rank works in its own part of space (and with bricks reads mostly
  // its own part of the other mesh). The same samples either way: sampling is keyed by face.
  const auto ranks = static_cast<std::uint64_t>(Cluster::size()), me = static_cast<std::uint64_t>(Cluster::rank());
  const std::uint64_t first = chunks.size() * me / ranks, last = chunks.size() * (me + 1) / ranks;
  std::uint64_t expected_faces = 0, faces_done = 0;
  std::uint64_t most_samples = 0;
  for (std::uint64_t k = first; k < last; ++k) {
    expected_faces += chunks[k].count;
    most_samples += chunks[k].max_samples;
  }
  if (spill) spill->reserve(most_samples);
  for (std::uint64_t k = first; k < std::max(first, loop.start()); ++k) faces_done += chunks[k].count;
  ctl.begin(std::string(what) + ": sampling " + (spec.side == Side::forward ? o.mesh_a : o.mesh_b), expected_faces,
            "faces");
  // Read ahead (not when the threads read their blocks themselves).
  const bool ahead = !loop.direct();
  std::future<void> next;
  const std::uint64_t start = std::max(first, loop.start());
  if (ahead && start < last) next = std::async(std::launch::async, [&loop, start] { loop.read_chunk(start); });
  for (std::uint64_t k = start; k < last; ++k) {
    if (next.valid()) next.get();
    if (ahead && k + 1 < last) next = std::async(std::launch::async, [&loop, k] { loop.read_chunk(k + 1); });
    loop.settle_chunk(k);
    loop.gather_and_commit(k, res.faces_tested);
    ++res.chunks_settled;
    faces_done += chunks[k].count;
    ctl.update(faces_done);
    if (ctl.cancelled()) {
      if (next.valid()) next.wait();
      if (sink) sink->flush();  // what is done is committed before we stop
      throw Interrupted();
    }
  }
  ctl.end();
  if (sink) sink->flush();
  loop.release();
  malloc_trim(0);
  res.brick_loads = index->loads();
  loop.merge_ranks(res.faces_tested, res.brick_loads);
  loop.add_vertices(*res.vertices);
  if (o.bounds) res.bounds = loop.finish_bounds();
  res.seconds = clock.seconds();
  res.accumulator = loop.total();
  res.stats = loop.total().stats();
  res.stats.vertices_evaluated = res.vertices->evaluated;
  res.stats.beyond_counted = o.max_distance.has_value();
  if (o.max_distance) res.max_distance = sample_filter(o, spec.diagonal).max_distance;
  res.stats.boundary_counted = o.ignore_boundary;
  // The percentiles: here from the spill; with a run file, from its samples (finish_side).
  if (spill) res.stats.percentiles = side_percentiles(*spill, plan.chunk, ctl, what);
  if (res.bounds) {
    res.stats.upper = res.bounds->upper;
    res.bound_tolerance = o.bound_tolerance / 100.0 * spec.diagonal;
  }
  if (o.verify > 0)
    res.verify = verify_side(pivot, other, *index, loop.sampling(), o.verify, o.seed, spec.side, plan, ctl);
  return res;
}

}  // namespace metro
