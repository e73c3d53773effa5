#pragma once
// NearestIndex: the non-pivot mesh as the comparison sees it — one FaceGrid in memory, or
// bricks on disk (brick_index.cpp) when it is larger than its share of the budget.

#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>

#include "metro/index/face_grid.h"
#include "metro/core/control.h"
#include "metro/ingest/ingest.h"
#include "metro/core/temp_dir.h"

namespace metro {

class NearestIndex {
public:
  // Where the previous answer was: queries start from it.
  struct Hint {
    std::uint32_t part = std::numeric_limits<std::uint32_t>::max();
    std::uint32_t local = std::numeric_limits<std::uint32_t>::max();
  };
  class Scratch {
  public:
    virtual ~Scratch() = default;
  };

  // A face within a range of a point (within()).
  struct Candidate {
    double d2;  // squared distance to the range's centre c
    double d;   // its square root
    std::uint32_t part, local;
    Vec3 point;  // the face's closest point to c
    bool operator<(const Candidate& o) const { return d2 < o.d2; }
  };

  virtual ~NearestIndex() = default;
  virtual std::unique_ptr<Scratch> make_scratch() const = 0;
  // The nearest face (ties: lowest face id); updates `hint`.
  virtual NearestHit nearest(const Vec3& p, Hint& hint, Scratch& s, std::uint64_t& tested) const = 0;
  // Every face within sqrt(r2) of c, with its exact squared distance (unsorted).
  virtual void within(const Vec3& c, double r2, std::vector<Candidate>& out, Scratch& s, std::uint64_t& tested) const = 0;
  // Tests p against one candidate, updating best.
  virtual void test(const Vec3& p, const Candidate& c, NearestHit& best, Scratch& s) const = 0;
  // The pseudo-normal at the last hit (for --sign-from reference).
  virtual Vec3 pseudo_normal(const NearestHit& hit, const Hint& hint, Scratch& s) const = 0;
  virtual double cell_size() const = 0;
  virtual std::uint64_t parts() const = 0;
  // Bricks read from disk so far (0 in memory): more than parts() means reloads.
  virtual std::uint64_t loads() const { return 0; }
  // A sort key for points that need the same part of the index (bricks: their brick's
  // place in the index's walk of the brick lattice); 0 when there is only one part.
  virtual std::uint64_t locality(const Vec3&) const { return 0; }
  virtual std::uint64_t memory_bytes() const = 0;
};

// The whole store in one grid. Declared here so that the sampling loop can call it
// without virtual dispatch (side_runner.cpp).
class MemoryIndex final : public NearestIndex {
public:
  MemoryIndex(const TriangleStore& store, double cell_factor);

  struct GridScratch final : Scratch {
    FaceGrid::ScratchPtr s;
    std::vector<FaceGrid::RangeHit> range;
  };
  std::unique_ptr<Scratch> make_scratch() const override;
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
  // The grid's own, for the sampling loop's bins (side_runner.cpp).
  bool gather(const Box3& box, double max_cells, std::vector<std::uint32_t>& out, Scratch& s) const {
    return grid_->gather(box, max_cells, out, *static_cast<GridScratch&>(s).s);
  }
  const GridTriangle& triangle(std::uint32_t local) const { return grid_->triangle(local); }
  double scale() const { return grid_->scale(); }
  void test(const Vec3& p, std::uint32_t local, NearestHit& best) const { grid_->test(p, local, best); }
  Vec3 pseudo_normal(const NearestHit& hit, const Hint&, Scratch& s) const override {
    return grid_->pseudo_normal(hit, *static_cast<GridScratch&>(s).s);
  }
  double cell_size() const override { return grid_->cell_size(); }
  std::uint64_t parts() const override { return 1; }
  std::uint64_t memory_bytes() const override { return grid_->memory_bytes(); }

private:
  std::unique_ptr<FaceGrid> grid_;
};

std::unique_ptr<NearestIndex> make_memory_index(const TriangleStore& store, double cell_factor = 1.0);
// Bricks on disk in `tmp` with an LRU cache of `cache_bytes` (brick_index.cpp).
std::unique_ptr<NearestIndex> make_brick_index(const TriangleStore& store, double cell_factor, std::size_t cache_bytes,
                                               TempDir& tmp, const Control& ctl);
// One grid if it fits `budget`, else bricks.
std::unique_ptr<NearestIndex> make_index(const TriangleStore& store, double cell_factor, std::size_t budget, TempDir& tmp,
                                         const Control& ctl);

}  // namespace metro
