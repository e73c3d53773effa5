// TriangleStore's free functions (triangle_store.h).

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

}  // namespace metro
