// TriangleStore's free functions (triangle_store.h), and the Morton key of the stores'
// order (ingest.h).

#include <algorithm>
#include <cmath>

#include "metro/core/morton.h"
#include "metro/ingest/ingest.h"
#include "ingest/store_impl.h"

namespace metro {

using detail::FileStore;
using detail::StoreRec;

std::size_t TriangleStore::record_bytes(bool float_coords) {
  return float_coords ? sizeof(StoreRec<float>) : sizeof(StoreRec<double>);
}

std::unique_ptr<TriangleStore> open_store(const std::string& path, bool float_coords,
                                          const std::optional<Box3>& frame) {
  std::unique_ptr<TriangleStore> s;
  if (float_coords) s = std::make_unique<FileStore<float>>(path);
  else s = std::make_unique<FileStore<double>>(path);
  if (frame) s->set_order_frame(*frame);
  return s;
}

std::uint64_t morton_key(const Vec3& p, const Box3& box) {
  std::uint64_t q[3];
  for (int a = 0; a < 3; ++a) {
    double ext = box.hi[a] - box.lo[a];
    double t = ext > 0 ? (p[a] - box.lo[a]) / ext : 0.0;
    double s = std::floor(t * 2097152.0);
    q[a] = static_cast<std::uint64_t>(std::clamp(s, 0.0, 2097151.0));
  }
  return morton3(q[0], q[1], q[2]);
}

}  // namespace metro
