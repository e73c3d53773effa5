#pragma once
// MemoryIndex: the whole other mesh in one FaceGrid. Private to the index stage: the side
// loop sees only NearestIndex; the engine's bins (bin_query.h) call the grid directly.

#include <cmath>
#include <memory>
#include <vector>

#include "index/engine_state.h"
#include "metro/index/nearest_index.h"

namespace metro {

class MemoryIndex final : public NearestIndex {
public:
  MemoryIndex(const TriangleStore& store, double cell_factor);

  struct GridScratch final : Scratch {
    FaceGrid::ScratchPtr s;
    std::vector<FaceGrid::RangeHit> range;
    EngineState engine;
  };
  std::unique_ptr<Scratch> make_scratch(bool check) const override;
  NearestHit nearest(const Vec3& p, Hint& hint, Scratch& s, std::uint64_t& tested) const override {
    NearestHit best;
    grid_->nearest(p, hint.local, best, *static_cast<GridScratch&>(s).s, tested);
    hint.part = 0;
    hint.local = best.local;
    return best;
  }
  void within(const Vec3& c, double r2, std::vector<Candidate>& out, Scratch& s, std::uint64_t& tested) const override {
    auto& gs = static_cast<GridScratch&>(s);
    gs.range.clear();
    grid_->within(c, r2, gs.range, *gs.s, tested);
    for (const auto& h : gs.range) out.push_back({h.d2, std::sqrt(h.d2), 0, h.local, h.point});
  }
  void test(const Vec3& p, const Candidate& c, NearestHit& best, Scratch&) const override { grid_->test(p, c.local, best); }
  Vec3 pseudo_normal(const NearestHit& hit, const Hint&, Scratch& s) const override {
    return grid_->pseudo_normal(hit, *static_cast<GridScratch&>(s).s);
  }
  bool on_boundary(const NearestHit& hit, Scratch& s) const override {
    return grid_->on_boundary(hit, *static_cast<GridScratch&>(s).s);
  }
  void signed_errors(const SampleBlockView& block, SignFrom sign, double tile, Scratch& s, double* error,
                     std::uint64_t& tested, NearestHit* hits) const override;
  PreparedTriangle triangle(const NearestHit& hit, Scratch&) const override { return grid_->triangle(hit.local); }
  double cell_size() const override { return grid_->cell_size(); }
  std::uint64_t parts() const override { return 1; }
  std::uint64_t memory_bytes() const override { return grid_->memory_bytes(); }

  // The grid's own, for the engine's bins (bin_query.h).
  bool gather(const Box3& box, double max_cells, std::vector<std::uint32_t>& out, Scratch& s) const {
    return grid_->gather(box, max_cells, out, *static_cast<GridScratch&>(s).s);
  }
  const GridTriangle& triangle(std::uint32_t local) const { return grid_->triangle(local); }
  double scale() const { return grid_->scale(); }
  void test(const Vec3& p, std::uint32_t local, NearestHit& best) const { grid_->test(p, local, best); }

private:
  std::unique_ptr<FaceGrid> grid_;
};

}  // namespace metro
