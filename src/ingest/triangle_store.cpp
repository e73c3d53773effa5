// TriangleStore's free functions (triangle_store.h).

#include "ingest/store_impl.h"

namespace metro {

using detail::FileStore;
using detail::SoupRec;

std::size_t TriangleStore::record_bytes(bool float_coords) {
  return float_coords ? sizeof(SoupRec<float>) : sizeof(SoupRec<double>);
}

std::unique_ptr<TriangleStore> open_store(const std::string& path, bool float_coords) {
  if (float_coords) return std::make_unique<FileStore<float>>(path);
  return std::make_unique<FileStore<double>>(path);
}

}  // namespace metro
