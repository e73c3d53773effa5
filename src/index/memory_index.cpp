#include "index/memory_index.h"

#include <cmath>

#include "index/bin_query.h"
#include "index/group_query.h"

namespace metro {

MemoryIndex::MemoryIndex(const TriangleStore& store, double cell_factor) {
  // One pass for the cell size (totals in store order, as the bricks take them), then the
  // grid reads the store again block by block.
  MeshTotals totals;
  std::vector<StoredTriangle> tris;
  for_each_block(store, tris, [&](std::uint64_t, const std::vector<StoredTriangle>& block) {
    for (const auto& t : block) totals.add(t.v);
  });
  const double cell = cell_size_for(totals, cell_factor);
  grid_ = std::make_unique<FaceGrid>(
      static_cast<std::size_t>(store.size()),
      [&store](std::size_t first, std::size_t count, std::vector<StoredTriangle>& out) { store.read(first, count, out); },
      totals.box.empty() ? Vec3{} : totals.box.lo, cell);
}

std::unique_ptr<NearestIndex::Scratch> MemoryIndex::make_scratch(bool check) const {
  auto s = std::make_unique<GridScratch>();
  s->s = grid_->make_scratch();
  s->engine.scratch = s.get();
  s->engine.check = check;
  return s;
}

// A group: from the grid's cells (settle_bin), or by range queries when settle_bin
// declines it (far from the mesh, or a reach over too many cells) or it is one sample.
void MemoryIndex::signed_errors(const SampleBlockView& block, SignFrom sign, double tile, Scratch& s, double* error,
                                std::uint64_t& tested, NearestHit* hits) const {
  EngineState& es = static_cast<GridScratch&>(s).engine;
  settle_block(*this, es, block, sign, tile, kMergeBins * tile, kMergeBinsMost * tile, error, hits,
               [&](const std::vector<std::uint32_t>& g, const BinFrame& frame, bool planar, auto& finish) {
                 if (g.size() > 1 && (planar ? settle_bin<true>(*this, es, g, frame, tile, finish)
                                             : settle_bin<false>(*this, es, g, frame, tile, finish)))
                   return;
                 settle_group(*this, es, g, tile, finish);
               });
  tested += es.tested;
  es.tested = 0;
}

std::unique_ptr<NearestIndex> make_memory_index(const TriangleStore& store, double cell_factor) {
  return std::make_unique<MemoryIndex>(store, cell_factor);
}

}  // namespace metro
