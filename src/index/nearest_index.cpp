#include "index/nearest_index.h"

#include <cmath>

namespace metro {

MemoryIndex::MemoryIndex(const TriangleStore& store, double cell_factor) {
  // One pass for the cell size (totals in store order, as the bricks take them), then the
  // grid reads the store again block by block.
  MeshTotals totals;
  std::vector<StoredTriangle> tris;
  for (std::uint64_t first = 0; first < store.size(); first += 1 << 16) {
    store.read(first, static_cast<std::size_t>(std::min<std::uint64_t>(1 << 16, store.size() - first)), tris);
    for (const auto& t : tris) totals.add(t.v);
  }
  const double cell = cell_size_for(totals, cell_factor);
  grid_ = std::make_unique<FaceGrid>(
      static_cast<std::size_t>(store.size()),
      [&store](std::size_t first, std::size_t count, std::vector<StoredTriangle>& out) { store.read(first, count, out); },
      totals.box.empty() ? Vec3{} : totals.box.lo, cell);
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
