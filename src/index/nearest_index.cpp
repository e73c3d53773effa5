// The index of the other mesh: in memory if it fits, else bricks (nearest_index.h).

#include "metro/index/nearest_index.h"

#include "metro/core/memory_budget.h"

namespace metro {


std::unique_ptr<NearestIndex> make_index(const TriangleStore& store, double cell_factor, std::size_t budget, TempDir& tmp,
                                         const Control& ctl) {
  if (index_fits_in_memory(store.size(), budget)) return make_memory_index(store, cell_factor);
  // The cache gets 3/4 of the share: the rest is for the bricks pinned by queries, the
  // threads' visit stamps and a brick being loaded.
  return make_brick_index(store, cell_factor, budget / 4 * 3, tmp, ctl);
}

}  // namespace metro
