#include "metro/sampling/chunk.h"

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
  for_each_block(pivot, tris, [&](std::uint64_t first, const std::vector<StoredTriangle>& block) {
    for (std::size_t i = 0; i < block.size(); ++i) {
      for (const Vec3& v : block[i].v) result.box.add(v);
      const double a = triangle_area(block[i].v);
      if (a > 0 && a < min_area) min_area = a;
      if (a < h2) small.add(a);
      std::uint64_t s = max_samples(block[i].v, sp);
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
