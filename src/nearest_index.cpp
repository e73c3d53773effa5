#include "nearest_index.h"

#include <cmath>

namespace metro {

MemoryIndex::MemoryIndex(const TriangleStore& store, double cell_factor) {
  std::vector<StoredTriangle> tris;
  store.read(0, static_cast<std::size_t>(store.size()), tris);
  Box3 box;
  for (const auto& t : tris)
    for (const auto& v : t.v) box.add(v);
  const double cell = choose_cell_size(tris, cell_factor);
  grid_ = std::make_unique<FaceGrid>(tris, box.empty() ? Vec3{} : box.lo, cell);
}

std::unique_ptr<NearestIndex::Scratch> MemoryIndex::make_scratch() const {
  auto s = std::make_unique<GridScratch>();
  s->s = grid_->make_scratch();
  return s;
}

std::unique_ptr<NearestIndex> make_memory_index(const TriangleStore& store, double cell_factor) {
  return std::make_unique<MemoryIndex>(store, cell_factor);
}

}  // namespace metro
