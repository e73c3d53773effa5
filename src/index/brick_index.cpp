// The out-of-core index of a non-pivot mesh larger than its share of the budget: bricks
// (a brick = the faces overlapping one cube of space and a halo of a few cells around
// it, with a FaceGrid of its own over those cells), kept on disk as runs of places in the
// mesh's store, whose faces a load reads back; a small directory in memory, and an LRU
// cache of loaded bricks. A query whose search ball stays inside a brick's halo needs no
// other brick; one whose ball leaves it visits the neighbours, nearest first. The answer
// is the same as the in-memory index's, bit for bit (same lattice, same exact distances,
// ties to the lowest face id).

#include <malloc.h>

#include <algorithm>
#include <atomic>
#include <functional>
#include <cmath>
#include <cstring>
#include <list>
#include <mutex>
#include <optional>
#include <unordered_map>

#include <oneapi/tbb/collaborative_call_once.h>
#include <oneapi/tbb/parallel_for.h>

#include "index/engine_state.h"
#include "index/group_query.h"
#include "metro/core/error.h"
#include "metro/core/memory_budget.h"
#include "metro/core/morton.h"
#include "metro/core/tolerances.h"
#include "metro/index/nearest_index.h"
#include "metro/ingest/external_sort.h"
#include "metro/ingest/record_file.h"

namespace metro {

namespace {

#pragma pack(push, 1)
// A run of consecutive store places that all touch one brick, in the bricks' sort (by
// brick, then place).
struct BrickRun {
  std::uint64_t brick;  // Morton code of the brick's coordinates
  std::uint64_t start;
  std::uint32_t count;
  bool operator<(const BrickRun& o) const { return brick != o.brick ? brick < o.brick : start < o.start; }
};
// A brick's run in the bricks' file (the directory holds the brick).
struct PlaceRun {
  std::uint64_t start;
  std::uint32_t count;
};
#pragma pack(pop)

std::uint64_t brick_key(int x, int y, int z) {
  return morton3(static_cast<std::uint64_t>(x), static_cast<std::uint64_t>(y), static_cast<std::uint64_t>(z));
}

struct Brick {
  std::unique_ptr<FaceGrid> grid;
  std::uint64_t serial = 0;
  std::size_t bytes = 0;
};

struct BrickInfo {
  int x, y, z;
  std::uint64_t offset = 0, runs = 0;  // its runs in the bricks' file
  std::uint64_t count = 0;             // its faces
  Box3 region;  // the brick's cube: the cubes partition space
  Box3 grown;   // the cube and its halo: every face touching it is in the brick
  // The part of the cube that its faces' boxes reach (of the faces touching the cube): the
  // lower bound of a query's distance to the brick. A face's point nearest a query lies in
  // some cube, which the face touches, so in that cube's `reach` too.
  Box3 reach;
};

// BrickInfo::reach: the box of the corners of the brick's faces that touch its cube
// (`faces`), grown by a hair for the cube test's slack, clipped to the cube (on an axis
// where the two miss by rounding, the cube's span).
Box3 core_reach(const Box3& faces, const Box3& cube) {
  Box3 out = cube;
  if (faces.empty()) return out;
  const double hair = 1e-9 * (cube.hi.x - cube.lo.x);
  for (int a = 0; a < 3; ++a) {
    const double lo = std::max(cube.lo[a], faces.lo[a] - hair), hi = std::min(cube.hi[a], faces.hi[a] + hair);
    if (lo <= hi) out.lo[a] = lo, out.hi[a] = hi;
  }
  return out;
}

// Whether the ball of centre p and radius r lies inside the box.
bool ball_inside(const Box3& b, const Vec3& p, double r) {
  for (int a = 0; a < 3; ++a)
    if (!(p[a] - r >= b.lo[a] && p[a] + r <= b.hi[a])) return false;
  return true;
}

// A census bin: the cell of side `bin` (21 bits an axis, wrapped) of point p.
std::uint64_t bin_key(const Vec3& p, double bin) {
  auto c = [&](double v) { return static_cast<std::uint64_t>(static_cast<std::int64_t>(std::floor(v / bin))) & 0x1fffff; };
  return c(p.x) | c(p.y) << 21 | c(p.z) << 42;
}

// The faces a brick of side `side` holds, on average over the faces: the census bins
// gathered into bricks by their corner.
double faces_per_brick(const std::unordered_map<std::uint64_t, std::uint32_t>& census, double bin, double side) {
  std::unordered_map<std::uint64_t, std::uint64_t> bricks;
  const double r = bin / side;
  auto up = [&](std::uint64_t k, int shift) {
    std::int64_t v = static_cast<std::int64_t>((k >> shift) & 0x1fffff);
    if (v >= (1 << 20)) v -= 1 << 21;  // the wrapped negatives
    return static_cast<std::uint64_t>(static_cast<std::int64_t>(std::floor((static_cast<double>(v) + 0.5) * r))) & 0x1fffff;
  };
  for (const auto& [k, count] : census) bricks[up(k, 0) | up(k, 21) << 21 | up(k, 42) << 42] += count;
  double sum = 0, sum2 = 0;
  for (const auto& [k, count] : bricks) {
    sum += static_cast<double>(count);
    sum2 += static_cast<double>(count) * static_cast<double>(count);
  }
  return sum > 0 ? sum2 / sum : 0;
}

class BrickIndex final : public NearestIndex {
public:
  BrickIndex(const TriangleStore& store, double cell_factor, std::size_t cache_bytes, TempDir& tmp, const Control& ctl)
      : cache_bytes_(cache_bytes) {
    // Pass 1: the lattice, from the same totals the in-memory index uses, and a census of
    // the faces' centroids in bins of 16 mean edges of the first triangles read (about
    // one bin per 600 faces of a scan), to measure how many faces a brick of a given side holds.
    MeshTotals totals;
    std::vector<StoredTriangle> tris;
    std::unordered_map<std::uint64_t, std::uint32_t> census;
    double bin = 0;
    for_each_block(store, tris, [&](std::uint64_t, const std::vector<StoredTriangle>& block) {
      for (const auto& t : block) totals.add(t.v);
      if (bin == 0 && totals.edges > 0) bin = 16 * totals.edges / (3.0 * static_cast<double>(totals.faces));
      if (bin > 0)
        for (const auto& t : block) ++census[bin_key((t.v[0] + t.v[1] + t.v[2]) / 3.0, bin)];
    });
    origin_ = totals.box.lo;
    scale_ = std::max({std::fabs(totals.box.lo.x), std::fabs(totals.box.lo.y), std::fabs(totals.box.lo.z),
                       std::fabs(totals.box.hi.x), std::fabs(totals.box.hi.y), std::fabs(totals.box.hi.z)});
    cell_ = cell_size_for(totals, cell_factor);
    // Bricks (cube and halo) of about 1/12 of the cache each. A first side from the
    // area, S^2 = target / (1.5 faces / area), then corrected from the census: a rough or
    // folded surface (a scan's noise) has far more area than its extent, and a brick of
    // side S then holds many more faces than the area says. The measure is what a face's
    // brick holds, on average over the faces (sum of n^2 over sum of n).
    const double target = std::max(4096.0, static_cast<double>(cache_bytes) / 12.0 / kBrickBytesPerFace);
    const double density = totals.area > 0 ? static_cast<double>(totals.faces) / totals.area : 1.0;
    double side = std::sqrt(target / (1.5 * density));
    for (int round = 0; round < 3 && bin > 0 && side > 2 * bin; ++round) {
      const double held = faces_per_brick(census, bin, side);
      if (!(held > 0)) break;
      side *= std::clamp(std::sqrt(target / held), 0.5, 2.0);
    }
    census = {};
    // A halo of m cells around a cube of k: the range of a sample group spans about two
    // cells (docs/algorithms.md), and samples far from the other mesh want more. The cube
    // and its halo together, k + 2 m cells a side, hold the target.
    const int total = static_cast<int>(std::ceil(side / cell_));
    const int m = std::max(3, total / 32);
    k_ = std::max(8, total - 2 * m);
    brick_size_ = k_ * cell_;
    halo_ = m * cell_;
    build(store, tmp, ctl);
  }

  // The bricks' file goes with the index (a side's bricks stayed on disk through the
  // next side). The store must outlive the index: loads read it.
  ~BrickIndex() override {
    if (!path_.empty()) remove_tree(path_);
  }

  struct BrickScratch final : Scratch {
    struct Entry {
      std::uint64_t serial = 0;
      FaceGrid::ScratchPtr s;
    };
    std::unordered_map<std::uint32_t, Entry> grids;
    std::unordered_map<std::uint32_t, std::shared_ptr<Brick>> pinned;
    std::vector<FaceGrid::RangeHit> range;
    std::vector<std::pair<double, std::uint32_t>> order;
    std::vector<std::pair<std::uint32_t, std::size_t>> seen;  // (face id, candidate)
    std::vector<Candidate> keep;
    std::uint32_t last = std::numeric_limits<std::uint32_t>::max();  // the brick of the last one-brick range
    EngineState engine;
  };
  std::unique_ptr<Scratch> make_scratch(bool check) const override {
    auto s = std::make_unique<BrickScratch>();
    s->engine.scratch = s.get();
    s->engine.check = check;
    return s;
  }
  // Groups by range queries only (the bins need one grid's cells); groups of small faces
  // up to a tile, as the bricks' halos allow.
  void signed_errors(const SampleBlockView& block, SignFrom sign, double tile, Scratch& s, double* error,
                     std::uint64_t& tested, NearestHit* hits) const override {
    EngineState& es = static_cast<BrickScratch&>(s).engine;
    settle_block(*this, es, block, sign, tile, kMergeGroups * tile, kMergeGroups * tile, error, hits,
                 [&](const std::vector<std::uint32_t>& g, const BinFrame&, bool, auto& finish) {
                   settle_group(*this, es, g, tile, finish);
                 });
    tested += es.tested;
    es.tested = 0;
  }

  NearestHit nearest(const Vec3& p, Hint& hint, Scratch& sc, std::uint64_t& tested) const override {
    auto& s = static_cast<BrickScratch&>(sc);
    if (s.pinned.size() > 4) s.pinned.clear();  // let bricks of earlier queries go
    NearestHit best;
    const double tol = rounding_tolerance(p, scale_);
    // The hint only if its brick is at hand: reading a brick back for a first bound costs
    // more than a query without one. If the hint's ball lies in that brick's halo, the
    // brick alone holds the answer, even when p is in a neighbour (which need not be read).
    bool hint_brick_suffices = false;
    if (hint.part < bricks_.size()) {
      Brick* hb = at_hand(s, hint.part);
      if (hb && hint.local < hb->grid->triangles()) {
        hb->grid->test(p, hint.local, best);
        best.part = hint.part;
        ++tested;
        hint_brick_suffices = ball_inside(bricks_[hint.part].grown, p, std::sqrt(best.d2) + 2 * tol);
      }
    }
    if (hint_brick_suffices) s.order.assign(1, {0.0, hint.part});
    else candidate_bricks(p, best.d2, s.order);
    for (const auto& [d2, id] : s.order) {
      if (d2 > best.d2 + tol * (2 * std::sqrt(best.d2) + tol)) break;
      Brick& b = pin(s, id);
      NearestHit h = best;
      b.grid->nearest(p, id == hint.part ? hint.local : std::numeric_limits<std::uint32_t>::max(), h, *scratch_of(s, id, b),
                      tested);
      if (h.d2 != best.d2 || h.face != best.face) {
        best = h;
        best.part = id;
      }
      // Every face within reach (ties and roundings included) is in this brick.
      if (ball_inside(bricks_[id].grown, p, std::sqrt(best.d2) + 2 * tol)) break;
    }
    hint.part = best.part;
    hint.local = best.local;
    return best;
  }

  void within(const Vec3& c, double r2, std::vector<Candidate>& out, Scratch& sc, std::uint64_t& tested) const override {
    auto& s = static_cast<BrickScratch&>(sc);
    s.pinned.clear();  // a new group: what the last one pinned may go
    const std::uint32_t home = brick_of(c);
    // One brick when the range lies in its halo: the last group's if it is at hand, else
    // the centre's own.
    const double reach = std::sqrt(r2) * kRangeSlack + kRangeFloor;
    if (s.last < bricks_.size() && ball_inside(bricks_[s.last].grown, c, reach) && at_hand(s, s.last)) {
      s.order.assign(1, {0.0, s.last});
    } else if (home < bricks_.size() && ball_inside(bricks_[home].grown, c, reach)) {
      s.order.assign(1, {0.0, home});
      s.last = home;
    } else {
      candidate_bricks(c, r2, s.order);
    }
    const std::size_t first = out.size();
    for (const auto& [d2, id] : s.order) {
      if (d2 > r2 * kRangeSlack + kRangeFloor2) break;
      Brick& b = pin(s, id);
      s.range.clear();
      b.grid->within(c, r2, s.range, *scratch_of(s, id, b), tested);
      for (const auto& h : s.range) out.push_back({h.d2, std::sqrt(h.d2), id, h.local, h.point});
    }
    if (s.order.size() > 1) {
      // A face in several bricks (across a border, or in a halo) is a candidate once.
      s.seen.clear();
      for (std::size_t i = first; i < out.size(); ++i) s.seen.push_back({pinned_grid(s, out[i].part).face_id(out[i].local), i});
      std::sort(s.seen.begin(), s.seen.end());
      std::size_t w = first;
      for (std::size_t i = 0; i < s.seen.size(); ++i)
        if (i == 0 || s.seen[i].first != s.seen[i - 1].first) s.keep.push_back(out[s.seen[i].second]);
      for (const auto& cand : s.keep) out[w++] = cand;
      out.resize(w);
      s.keep.clear();
    }
  }

  void test(const Vec3& p, const Candidate& cand, NearestHit& best, Scratch& sc) const override {
    // The group's candidates are pinned by within() until the next group.
    const double d2 = best.d2;
    const std::uint32_t face = best.face;
    Brick& b = pin(static_cast<BrickScratch&>(sc), cand.part);
    b.grid->test(p, cand.local, best);
    if (best.d2 != d2 || best.face != face) best.part = cand.part;
  }

  PreparedTriangle triangle(const NearestHit& hit, Scratch& sc) const override {
    auto& s = static_cast<BrickScratch&>(sc);
    if (s.pinned.size() > 8 && !s.pinned.count(hit.part)) s.pinned.clear();  // (bricks of earlier groups)
    return pin(s, hit.part).grid->triangle(hit.local);
  }

  Vec3 pseudo_normal(const NearestHit& hit, const Hint&, Scratch& sc) const override {
    auto& s = static_cast<BrickScratch&>(sc);
    Brick& own = pin(s, hit.part);
    const GridTriangle t = own.grid->triangle(hit.local);
    // Every face through the point touches the point's cell, which one brick holds.
    std::uint32_t id = brick_of(hit.point);
    if (id >= bricks_.size()) id = hit.part;
    Brick& b = pin(s, id);
    return b.grid->pseudo_normal(t, hit.feature, hit.point, *scratch_of(s, id, b));
  }

  bool on_boundary(const NearestHit& hit, Scratch& sc) const override {
    if (hit.feature == Feature::face) return false;
    auto& s = static_cast<BrickScratch&>(sc);
    const GridTriangle t = pin(s, hit.part).grid->triangle(hit.local);
    std::uint32_t id = brick_of(hit.point);  // as pseudo_normal: the point's cell's brick
    if (id >= bricks_.size()) id = hit.part;
    Brick& b = pin(s, id);
    return b.grid->on_boundary(t, hit.feature, hit.point, *scratch_of(s, id, b));
  }

  double cell_size() const override { return cell_; }
  std::uint64_t parts() const override { return bricks_.size(); }
  // Strips of kStrip x kStrip bricks across y and z, each walked along x, one way then
  // the other: a brick's neighbours are in the column before or after it in its strip,
  // so with about 3 kStrip^2 bricks in the cache each brick is read about once (plus
  // once more for the faces of samples across a strip's border), where a Morton order
  // would read the bricks along its seams again and again.
  std::uint64_t locality(const Vec3& p) const override {
    std::int64_t c[3];
    for (int a = 0; a < 3; ++a)
      c[a] = static_cast<std::int64_t>(std::clamp(std::floor((p[a] - origin_[a]) / brick_size_), 0.0, static_cast<double>(extent_[a] - 1)));
    const std::int64_t sy = c[1] / kStrip, sz = c[2] / kStrip;
    const std::int64_t ny = (extent_[1] + kStrip - 1) / kStrip;
    const std::int64_t strip = sz * ny + (sz % 2 ? ny - 1 - sy : sy);
    const std::int64_t x = strip % 2 ? extent_[0] - 1 - c[0] : c[0];
    const std::int64_t column = (c[2] % kStrip) * kStrip + (x % 2 ? kStrip - 1 - c[1] % kStrip : c[1] % kStrip);
    return static_cast<std::uint64_t>((strip * extent_[0] + x) * kStrip * kStrip + column);
  }
  std::uint64_t loads() const override {
    std::lock_guard<std::mutex> l(m_);
    return loads_;
  }
  std::uint64_t memory_bytes() const override {
    std::lock_guard<std::mutex> l(m_);
    return used_;
  }

private:
  // A brick in the making: its open run of store places [start, end), its faces, whether
  // one touches its cube (not only its halo), and the box of those faces' corners.
  struct OpenBrick {
    std::uint64_t start = 0, end = 0, count = 0;
    bool core = false;
    Box3 faces;
    BrickRun run(std::uint64_t key) const { return {key, start, static_cast<std::uint32_t>(end - start)}; }
  };
  // A face's brick: the face's place in its block, whether it touches the brick's cube.
  struct Touch { std::uint64_t brick; std::uint32_t at; bool core; };

  // A brick is a list of runs of consecutive store places: the store is in the Morton order
  // of its faces' centroids, so the faces that touch a brick come in a few long runs. Only
  // the runs are sorted (by brick, then place), not the faces: no copy of the coordinates.
  void build(const TriangleStore& store, TempDir& tmp, const Control& ctl) {
    ExternalSorter<BrickRun> sorter(std::max<std::size_t>(cache_bytes_ / 2, std::size_t(8) << 20), tmp, "bricks");
    std::unordered_map<std::uint64_t, OpenBrick> open;
    cut_store(store, open, sorter, ctl);
    for (const auto& [key, o] : open)  // (a run's count fits 32 bits: a mesh has fewer than 2^32 faces)
      if (o.count > 0) sorter.push(o.run(key));
    sorter.finish();
    path_ = tmp.unique("bricks");
    write_directory(sorter, open);
    source_ = runs_source(store, std::make_shared<RecordFile<PlaceRun>>(path_));
  }

  // The store read a block of faces at a time, each slice cut into its bricks on all
  // threads, a part at a time, then added to the bricks' open runs in store order (a run
  // that breaks to the sort).
  void cut_store(const TriangleStore& store, std::unordered_map<std::uint64_t, OpenBrick>& open,
                 ExternalSorter<BrickRun>& sorter, const Control& ctl) const {
    constexpr std::size_t kParts = 16, kSlice = 8192;
    std::vector<std::vector<Touch>> parts(kParts);
    std::vector<StoredTriangle> tris;
    std::uint64_t last_key = std::numeric_limits<std::uint64_t>::max();
    OpenBrick* last = nullptr;
    auto add = [&](const Touch& r, std::uint64_t place, const StoredTriangle& t) {
      if (r.brick != last_key) {
        last_key = r.brick;
        last = &open[r.brick];
      }
      OpenBrick& o = *last;
      if (o.count == 0 || o.end != place) {
        if (o.count > 0) sorter.push(o.run(r.brick));
        o.start = place;
      }
      o.end = place + 1;
      ++o.count;
      if (r.core) {
        o.core = true;
        for (int k = 0; k < 3; ++k) o.faces.add(t.v[k]);  // (as stored: the store gives them exactly)
      }
    };
    ctl.begin("bricks: sorting faces into bricks", store.size(), "faces");
    for_each_block(store, tris, [&](std::uint64_t first, const std::vector<StoredTriangle>& block) {
      const std::size_t m = block.size();
      for (std::size_t s0 = 0; s0 < m; s0 += kSlice) {
        const std::size_t k = std::min(kSlice, m - s0);
        tbb::parallel_for(std::size_t(0), kParts, [&](std::size_t part) {
          parts[part].clear();
          for (std::size_t i = s0 + k * part / kParts; i < s0 + k * (part + 1) / kParts; ++i)
            cut(block[i], static_cast<std::uint32_t>(i), parts[part]);
        });
        for (const auto& part : parts)
          for (const Touch& r : part) add(r, first + r.at, block[r.at]);
      }
      ctl.update(first + m);
      ctl.check();
    });
    ctl.end();
  }

  // The bricks that face t (at `at` in its block) overlaps, cube or halo.
  void cut(const StoredTriangle& t, std::uint32_t at, std::vector<Touch>& out) const {
    const double eps = kCellSlack * cell_;
    const Vec3 half{0.5 * brick_size_ + eps, 0.5 * brick_size_ + eps, 0.5 * brick_size_ + eps};
    const Vec3 grown_half = half + Vec3{halo_, halo_, halo_};
    int lo[3], hi[3];
    for (int a = 0; a < 3; ++a) {
      const double mn = std::min({t.v[0][a], t.v[1][a], t.v[2][a]}) - eps;
      const double mx = std::max({t.v[0][a], t.v[1][a], t.v[2][a]}) + eps;
      lo[a] = std::max(0, static_cast<int>(std::floor((mn - halo_ - origin_[a]) / brick_size_)));
      hi[a] = std::max(0, static_cast<int>(std::floor((mx + halo_ - origin_[a]) / brick_size_)));
    }
    const bool single = lo[0] == hi[0] && lo[1] == hi[1] && lo[2] == hi[2];
    std::optional<CellOverlap> in_grown, in_core;
    if (!single) in_grown.emplace(t.v[0], t.v[1], t.v[2], grown_half), in_core.emplace(t.v[0], t.v[1], t.v[2], half);
    for (int z = lo[2]; z <= hi[2]; ++z)
      for (int y = lo[1]; y <= hi[1]; ++y)
        for (int x = lo[0]; x <= hi[0]; ++x) {
          bool core = true;
          if (!single) {
            const Vec3 ctr = origin_ + Vec3{(x + 0.5) * brick_size_, (y + 0.5) * brick_size_, (z + 0.5) * brick_size_};
            if (!(*in_grown)(ctr)) continue;
            core = (*in_core)(ctr);
          }
          out.push_back({brick_key(x, y, z), at, core});
        }
  }

  // The sorted runs into the bricks' file and the directory. A brick whose cube no face
  // touches (only its halo) is not kept: its faces are in the bricks they touch.
  void write_directory(ExternalSorter<BrickRun>& sorter, const std::unordered_map<std::uint64_t, OpenBrick>& open) {
    RecordWriter<PlaceRun> w(path_, std::size_t(1) << 20);
    BrickRun r;
    bool have = sorter.next(r);
    while (have) {
      const std::uint64_t key = r.brick;
      const OpenBrick& o = open.at(key);
      BrickInfo b;
      b.offset = w.count();
      b.count = o.count;
      for (; have && r.brick == key; have = sorter.next(r))
        if (o.core) w.push(PlaceRun{r.start, r.count});
      if (!o.core) continue;
      b.runs = w.count() - b.offset;
      const int c[3] = {static_cast<int>(morton_compact(key)), static_cast<int>(morton_compact(key >> 1)),
                        static_cast<int>(morton_compact(key >> 2))};
      b.x = c[0], b.y = c[1], b.z = c[2];
      for (int a = 0; a < 3; ++a) extent_[a] = std::max<std::int64_t>(extent_[a], c[a] + 1);
      const Vec3 lo = origin_ + Vec3{b.x * brick_size_, b.y * brick_size_, b.z * brick_size_};
      const Vec3 side{brick_size_, brick_size_, brick_size_}, h{halo_, halo_, halo_};
      b.region = Box3{lo, lo + side};
      b.grown = Box3{lo - h, lo + side + h};
      b.reach = core_reach(o.faces, b.region);
      index_[key] = static_cast<std::uint32_t>(bricks_.size());
      bricks_.push_back(b);
    }
    w.close();
  }

  // A brick's faces, a block at a time, read by the grid's build from the store, run by
  // run (from several threads at once: each call finds its first run).
  static std::function<FaceGrid::TriangleSource(const BrickInfo&)> runs_source(
      const TriangleStore& store, std::shared_ptr<RecordFile<PlaceRun>> file) {
    return [file, &store](const BrickInfo& info) -> FaceGrid::TriangleSource {
      auto runs = std::make_shared<std::vector<PlaceRun>>(static_cast<std::size_t>(info.runs));
      file->read(info.offset, static_cast<std::size_t>(info.runs), runs->data());
      auto begin = std::make_shared<std::vector<std::uint64_t>>(runs->size() + 1, 0);  // the runs' first faces
      for (std::size_t i = 0; i < runs->size(); ++i) (*begin)[i + 1] = (*begin)[i] + (*runs)[i].count;
      return [&store, runs, begin](std::size_t first, std::size_t count, std::vector<StoredTriangle>& out) {
        out.clear();
        out.reserve(count);
        std::vector<StoredTriangle> part;
        auto i = static_cast<std::size_t>(std::upper_bound(begin->begin(), begin->end(), first) - begin->begin() - 1);
        for (std::uint64_t at = first, end = first + count; at < end; ++i) {
          const std::uint64_t skip = at - (*begin)[i];
          const std::uint64_t take = std::min<std::uint64_t>((*runs)[i].count - skip, end - at);
          store.read((*runs)[i].start + skip, static_cast<std::size_t>(take), part);
          out.insert(out.end(), part.begin(), part.end());
          at += take;
        }
      };
    };
  }

  std::uint32_t brick_of(const Vec3& p) const {
    int c[3];
    for (int a = 0; a < 3; ++a) c[a] = static_cast<int>(std::floor((p[a] - origin_[a]) / brick_size_));
    if (c[0] < 0 || c[1] < 0 || c[2] < 0) return std::numeric_limits<std::uint32_t>::max();
    auto it = index_.find(brick_key(c[0], c[1], c[2]));
    return it == index_.end() ? std::numeric_limits<std::uint32_t>::max() : it->second;
  }

  // The bricks that may hold a face within sqrt(r2) of p, nearest first.
  void candidate_bricks(const Vec3& p, double r2, std::vector<std::pair<double, std::uint32_t>>& out) const {
    out.clear();
    if (std::isfinite(r2)) {
      const double r = std::sqrt(r2);
      int lo[3], hi[3];
      double span = 1;
      for (int a = 0; a < 3; ++a) {
        lo[a] = std::max(0, static_cast<int>(std::floor((p[a] - r - origin_[a]) / brick_size_)));
        hi[a] = static_cast<int>(std::floor((p[a] + r - origin_[a]) / brick_size_));
        span *= std::max(0, hi[a] - lo[a] + 1);
      }
      if (span <= 64) {
        for (int z = lo[2]; z <= hi[2]; ++z)
          for (int y = lo[1]; y <= hi[1]; ++y)
            for (int x = lo[0]; x <= hi[0]; ++x) {
              auto it = index_.find(brick_key(x, y, z));
              if (it == index_.end()) continue;
              const double d2 = box_distance2(bricks_[it->second].reach, p);
              if (d2 <= r2 * kRangeSlack + kRangeFloor2) out.push_back({d2, it->second});
            }
        std::sort(out.begin(), out.end());
        return;
      }
    }
    for (std::uint32_t id = 0; id < bricks_.size(); ++id) {
      const double d2 = box_distance2(bricks_[id].reach, p);
      if (d2 <= r2 * kRangeSlack + kRangeFloor2) out.push_back({d2, id});
    }
    std::sort(out.begin(), out.end());
  }

  FaceGrid::Scratch* scratch_of(BrickScratch& s, std::uint32_t id, const Brick& b) const {
    auto& e = s.grids[id];
    if (e.serial != b.serial || !e.s) {
      if (s.grids.size() > 8) {  // forget bricks long gone
        for (auto it = s.grids.begin(); it != s.grids.end();) it = it->first == id ? std::next(it) : s.grids.erase(it);
      }
      e.serial = b.serial;
      e.s = b.grid->make_scratch();
    }
    return e.s.get();
  }

  // The grid of a brick this query has pinned.
  const FaceGrid& pinned_grid(BrickScratch& s, std::uint32_t id) const { return *s.pinned.at(id)->grid; }

  Brick& pin(BrickScratch& s, std::uint32_t id) const {
    auto it = s.pinned.find(id);
    if (it != s.pinned.end()) return *it->second;
    std::shared_ptr<Brick> b = get(id);
    Brick& ref = *b;
    s.pinned[id] = std::move(b);
    return ref;
  }

  // The brick if this query holds it or the cache has it (then pinned), else null.
  Brick* at_hand(BrickScratch& s, std::uint32_t id) const {
    auto it = s.pinned.find(id);
    if (it != s.pinned.end()) return it->second.get();
    std::shared_ptr<Brick> b;
    {
      std::lock_guard<std::mutex> l(m_);
      auto c = cache_.find(id);
      if (c == cache_.end()) return nullptr;
      lru_.splice(lru_.begin(), lru_, c->second.second);
      b = c->second.first;
    }
    Brick* ref = b.get();
    s.pinned[id] = std::move(b);
    return ref;
  }

  // The LRU cache.
  std::shared_ptr<Brick> get(std::uint32_t id) const {
    std::shared_ptr<Loading> loading;
    {
      std::lock_guard<std::mutex> l(m_);
      auto it = cache_.find(id);
      if (it != cache_.end()) {
        lru_.splice(lru_.begin(), lru_, it->second.second);
        return it->second.first;
      }
      auto& slot = loading_[id];
      if (!slot) slot = std::make_shared<Loading>();
      loading = slot;
    }
    // One build of a brick however many threads want it at once: the others join its
    // parallel work rather than build it again (the threads of a side walk the bricks in
    // the same order, and with two of them a quarter of the loads were such twins).
    tbb::collaborative_call_once(loading->once, [&] { loading->brick = load(id); });
    {
      std::lock_guard<std::mutex> l(m_);
      auto it = loading_.find(id);
      if (it != loading_.end() && it->second == loading) loading_.erase(it);
    }
    return loading->brick;
  }

  // Reads brick `id` and builds its grid into the cache.
  std::shared_ptr<Brick> load(std::uint32_t id) const {
    // Room first: the brick is built beside the cache, not on top of a full one (the
    // vertex pass of a 40M-face scan's side under 128M peaked there, 161 MB). The first
    // brick evicted that no query holds lends its arrays (room made either way).
    FaceGrid::Storage reuse;
    {
      std::lock_guard<std::mutex> l(m_);
      const double expect = static_cast<double>(bricks_[id].count) * kBrickBytesPerFace;
      while (!lru_.empty() &&
             static_cast<double>(used_) + std::max(expect, static_cast<double>(reuse.bytes())) > static_cast<double>(cache_bytes_))
        evict_oldest(&reuse, bricks_[id].count);
    }
    auto b = std::make_shared<Brick>();
    b->grid = std::make_unique<FaceGrid>(static_cast<std::size_t>(bricks_[id].count), source_(bricks_[id]), origin_, cell_,
                                         bricks_[id].grown, std::move(reuse));
    b->bytes = b->grid->memory_bytes();
    b->serial = ++serial_;
    bool trim = false;
    {
      std::lock_guard<std::mutex> l(m_);
      lru_.push_front(id);
      cache_[id] = {b, lru_.begin()};
      used_ += b->bytes;
      ++loads_;
      while (used_ > cache_bytes_ && lru_.size() > 1) evict_oldest();
      // Bricks freed and loaded again leave holes in the heap that would count against the
      // budget (glibc serves blocks of this size from the heap once it has freed one);
      // give them back now and then, outside the lock (a 10M-face scan at --memory-limit
      // 64M: 82 MB peak without, 74 MB with; 40M faces at 128M: 168 MB, 138 MB).
      if (evicted_ > cache_bytes_ / 2) {
        evicted_ = 0;
        trim = true;
      }
    }
    if (trim) malloc_trim(0);
    return b;
  }

  // The least recently used brick out of the cache (m_ held; a query that pins it keeps
  // it until the query lets it go). Its arrays go to `into` if that is empty, no query
  // holds the brick (none can pin it again once it has left the cache) and they hold a
  // brick of `faces` with at most half as much again to spare.
  void evict_oldest(FaceGrid::Storage* into = nullptr, std::uint64_t faces = 0) const {
    const std::uint32_t old = lru_.back();
    lru_.pop_back();
    auto& b = cache_[old].first;
    used_ -= b->bytes;
    if (into && into->tris.capacity() == 0 && b.use_count() == 1 && b->grid->capacity() >= faces &&
        static_cast<double>(b->grid->capacity()) <= 1.5 * static_cast<double>(faces))
      *into = b->grid->take_storage();
    else
      evicted_ += b->bytes;
    cache_.erase(old);
  }

  // A brick being loaded, and the threads that want it.
  struct Loading {
    tbb::collaborative_once_flag once;
    std::shared_ptr<Brick> brick;
  };

  std::size_t cache_bytes_;
  Vec3 origin_;
  double scale_ = 0;
  double cell_ = 1, brick_size_ = 1, halo_ = 0;
  static constexpr std::int64_t kStrip = 3;
  std::int64_t extent_[3] = {1, 1, 1};  // of the brick lattice
  int k_ = 8;
  std::string path_;
  std::vector<BrickInfo> bricks_;
  std::unordered_map<std::uint64_t, std::uint32_t> index_;
  std::function<FaceGrid::TriangleSource(const BrickInfo&)> source_;
  mutable std::mutex m_;
  mutable std::list<std::uint32_t> lru_;
  mutable std::unordered_map<std::uint32_t, std::pair<std::shared_ptr<Brick>, std::list<std::uint32_t>::iterator>> cache_;
  mutable std::size_t used_ = 0;
  mutable std::atomic<std::uint64_t> serial_{0};
  mutable std::uint64_t loads_ = 0;
  mutable std::size_t evicted_ = 0;  // bytes evicted since the last trim
  mutable std::unordered_map<std::uint32_t, std::shared_ptr<Loading>> loading_;  // bricks being built
};

}  // namespace

std::unique_ptr<NearestIndex> make_brick_index(const TriangleStore& store, double cell_factor, std::size_t cache_bytes,
                                               TempDir& tmp, const Control& ctl) {
  return std::make_unique<BrickIndex>(store, cell_factor, cache_bytes, tmp, ctl);
}

}  // namespace metro
