#include "nearest_index.h"

#include <cmath>

namespace metro {

namespace {

class MemoryIndex final : public NearestIndex {
public:
  MemoryIndex(const TriangleStore& store, double cell_factor) {
    std::vector<StoredTriangle> tris;
    store.read(0, static_cast<std::size_t>(store.size()), tris);
    Box3 box;
    for (const auto& t : tris)
      for (const auto& v : t.v) box.add(v);
    double cell = choose_cell_size(tris, cell_factor);
    grid_ = std::make_unique<FaceGrid>(tris, box.empty() ? Vec3{} : box.lo, cell);
  }

  struct GridScratch final : Scratch {
    FaceGrid::ScratchPtr s;
    std::vector<FaceGrid::RangeHit> range;
  };
  std::unique_ptr<Scratch> make_scratch() const override {
    auto s = std::make_unique<GridScratch>();
    s->s = grid_->make_scratch();
    return s;
  }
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
  double cell_size() const override { return grid_->cell_size(); }
  std::uint64_t parts() const override { return 1; }
  std::uint64_t memory_bytes() const override { return grid_->memory_bytes(); }

private:
  std::unique_ptr<FaceGrid> grid_;
};

}  // namespace

std::unique_ptr<NearestIndex> make_memory_index(const TriangleStore& store, double cell_factor) {
  return std::make_unique<MemoryIndex>(store, cell_factor);
}

}  // namespace metro
