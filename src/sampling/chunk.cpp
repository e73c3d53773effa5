#include "metro/sampling/chunk.h"

namespace metro {

std::vector<ChunkRange> plan_chunks(const TriangleStore& pivot, const SamplingParams& sp, std::size_t chunk_bytes,
                                    bool keep_samples, const Control& ctl) {
  std::vector<ChunkRange> plan;
  std::vector<StoredTriangle> tris;
  ChunkRange cur;
  std::uint64_t bytes = 0;
  const std::uint64_t max_faces = std::uint64_t(1) << 22;
  for_each_block(pivot, tris, [&](std::uint64_t first, const std::vector<StoredTriangle>& block) {
    for (std::size_t i = 0; i < block.size(); ++i) {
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
  return plan;
}

}  // namespace metro
