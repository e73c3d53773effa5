#include "metro/sampling/chunk.h"

#include <oneapi/tbb/blocked_range.h>
#include <oneapi/tbb/parallel_for.h>

#include <vector>

#include "metro/accumulate/exact_sum.h"

namespace metro {

ChunkPlan plan_chunks(const TriangleStore& pivot, const SamplingParams& sp, std::size_t chunk_bytes,
                      std::uint64_t max_faces, bool keep_samples,
                      const Control& ctl) {
  ChunkPlan result;
  std::vector<ChunkRange>& plan = result.ranges;
  ExactSum small;
  double min_area = std::numeric_limits<double>::infinity();
  const double h2 = sp.h * sp.h;
  std::vector<StoredTriangle> tris;
  ChunkRange cur;
  std::uint64_t bytes = 0;
  // A block's areas and sample counts on all threads (each face's its own), then the plan
  // in face order on one.
  std::vector<double> area;
  std::vector<std::uint64_t> most;
  for_each_block(pivot, tris, [&](std::uint64_t first, const std::vector<StoredTriangle>& block) {
    area.resize(block.size());
    most.resize(block.size());
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, block.size(), 1024), [&](const tbb::blocked_range<std::size_t>& r) {
      for (std::size_t i = r.begin(); i < r.end(); ++i) {
        area[i] = triangle_area(block[i].v);
        most[i] = max_samples(block[i].v, sp);
      }
    });
    for (std::size_t i = 0; i < block.size(); ++i) {
      for (const Vec3& v : block[i].v) result.box.add(v);
      const double a = area[i];
      if (a > 0 && a < min_area) min_area = a;
      if (a < h2) small.add(a);
      const std::uint64_t s = most[i];
      std::uint64_t b =
          sizeof(StoredTriangle) + (keep_samples ? FaceColumns::kRowBytes + s * SampleColumns::kRowBytes : 0);
      if (cur.count > 0 && (bytes + b > chunk_bytes || cur.count >= max_faces)) {
        plan.push_back(cur);
        cur = ChunkRange{first + i, 0, 0};
        bytes = 0;
      }
      if (cur.count == 0) cur.first = first + i;
      ++cur.count;
      cur.max_samples += s;
      bytes += b;
    }
    ctl.check();
  });
  if (cur.count > 0) plan.push_back(cur);
  result.small.area = small.value();
  result.small.min_area = min_area < std::numeric_limits<double>::infinity() ? min_area : 0.0;
  return result;
}

}  // namespace metro
