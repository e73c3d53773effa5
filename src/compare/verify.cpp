// --verify (verify.h).

#include "compare/verify.h"

#include <oneapi/tbb/blocked_range.h>
#include <oneapi/tbb/enumerable_thread_specific.h>
#include <oneapi/tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "metro/index/embree_index.h"

namespace metro {

// --verify: the N samples of smallest priority (a hash of seed, face and sample index, so
// the choice is independent of everything else) are regenerated, located with the grid
// again and with Embree, piece by piece over the other mesh so that Embree never needs
// more than the verify share of the budget.
VerifyResult verify_side(const TriangleStore& pivot, const TriangleStore& other, const NearestIndex& index,
                         const SamplingParams& sp, std::uint64_t n, std::uint64_t seed, Side side,
                         const MemoryPlan& plan, const Control& ctl) {
  struct Candidate {
    std::uint64_t priority, face, k;
    Vec3 p;
    bool operator<(const Candidate& c) const {
      if (priority != c.priority) return priority < c.priority;
      if (face != c.face) return face < c.face;
      return k < c.k;
    }
  };
  const CounterRng pick(seed, side == Side::forward ? RngStream::verify_forward : RngStream::verify_backward);
  std::vector<Candidate> heap;  // max-heap of the n best
  std::vector<StoredTriangle> tris;
  std::vector<Sample> samples;
  ctl.begin("verify: choosing samples", pivot.size(), "faces");
  for_each_block(pivot, tris, [&](std::uint64_t first, const std::vector<StoredTriangle>& block) {
    for (const auto& t : block) {
      samples.clear();
      sample_triangle(t.v, t.face, sp, samples);
      for (std::size_t s = 0; s < samples.size(); ++s) {
        Candidate c{pick.bits(t.face, static_cast<std::uint32_t>(s)), t.face, s, samples[s].p};
        if (heap.size() < n) {
          heap.push_back(c);
          std::push_heap(heap.begin(), heap.end());
        } else if (c < heap.front()) {
          std::pop_heap(heap.begin(), heap.end());
          heap.back() = c;
          std::push_heap(heap.begin(), heap.end());
        }
      }
    }
    ctl.update(first + block.size());
    ctl.check();
  });
  ctl.end();
  const std::size_t m = heap.size();
  std::vector<double> grid(m), oracle(m, std::numeric_limits<double>::infinity());
  tbb::enumerable_thread_specific<std::unique_ptr<NearestIndex::Scratch>> scratch([&] { return index.make_scratch(); });
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, m, 256), [&](const tbb::blocked_range<std::size_t>& r) {
    auto& s = scratch.local();
    NearestIndex::Hint hint;
    std::uint64_t tested = 0;
    for (std::size_t i = r.begin(); i != r.end(); ++i) grid[i] = index.nearest(heap[i].p, hint, *s, tested).d2;
  });
  // Embree over pieces of the other mesh.
  const std::uint64_t piece = std::max<std::uint64_t>(kStoreBlock, plan.verify / kEmbreeBytesPerTriangle);
  ctl.begin("verify: Embree", other.size(), "faces");
  for (std::uint64_t first = 0; first < other.size(); first += piece) {
    std::size_t k = static_cast<std::size_t>(std::min<std::uint64_t>(piece, other.size() - first));
    other.read(first, k, tris);
    EmbreeIndex embree(tris);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, m, 256), [&](const tbb::blocked_range<std::size_t>& r) {
      for (std::size_t i = r.begin(); i != r.end(); ++i) oracle[i] = std::min(oracle[i], embree.nearest(heap[i].p).d2);
    });
    ctl.update(first + k);
    ctl.check();
  }
  ctl.end();
  VerifyResult v;
  v.samples = m;
  for (std::size_t i = 0; i < m; ++i) v.max_abs_diff = std::max(v.max_abs_diff, std::fabs(std::sqrt(grid[i]) - std::sqrt(oracle[i])));
  return v;
}

}  // namespace metro
