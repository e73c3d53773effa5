#pragma once
// NearestIndex: the other mesh as a comparison queries it — one FaceGrid in memory
// (memory_index.cpp), or bricks on disk (brick_index.cpp) when it is larger than its share
// of the budget. Both answer single queries (nearest, within) and whole blocks of samples
// at once (signed_errors: the nearest-point engine of group_query.h and bin_query.cpp),
// so that the side loop never asks which one it has.
//
// Every answer is exact: the nearest face in double precision, ties to the lowest face id,
// the same whichever index, query or grouping gives it.

#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

#include "metro/core/control.h"
#include "metro/core/side.h"
#include "metro/core/memory_budget.h"
#include "metro/core/temp_dir.h"
#include "metro/index/face_grid.h"
#include "metro/ingest/triangle_store.h"
#include "metro/sampling/sample_faces.h"

namespace metro {

struct SampleBlockView;

class NearestIndex {
public:
  // Where the previous answer was: queries start from it.
  struct Hint {
    std::uint32_t part = std::numeric_limits<std::uint32_t>::max();
    std::uint32_t local = std::numeric_limits<std::uint32_t>::max();
  };
  // Per-thread state of the queries (the grid's accessors, the engine's buffers and
  // caches). Made by make_scratch, used by one thread at a time.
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
  // `check`: every answer of a group or bin is checked against the sample's own query
  // (std::logic_error if one differs; tests and bench_sides --check).
  virtual std::unique_ptr<Scratch> make_scratch(bool check = false) const = 0;
  // The nearest face (ties: lowest face id); updates `hint`.
  virtual NearestHit nearest(const Vec3& p, Hint& hint, Scratch& s, std::uint64_t& tested) const = 0;
  // Every face within sqrt(r2) of c, with its exact squared distance (unsorted).
  virtual void within(const Vec3& c, double r2, std::vector<Candidate>& out, Scratch& s, std::uint64_t& tested) const = 0;
  // Tests p against one candidate, updating best.
  virtual void test(const Vec3& p, const Candidate& c, NearestHit& best, Scratch& s) const = 0;
  // The pseudo-normal at a hit (for --sign-from reference).
  virtual Vec3 pseudo_normal(const NearestHit& hit, const Hint& hint, Scratch& s) const = 0;
  // Whether a hit lies on a boundary edge of the mesh (FaceGrid::on_boundary).
  virtual bool on_boundary(const NearestHit& hit, Scratch& s) const = 0;
  // The signed error of every sample of the block into error[0, samples): its distance to
  // the nearest face, negative where the sign's normal points away from the nearest point
  // (SPEC.md). `tile` is the side of a sample group (about the other mesh's mean edge);
  // exact distance evaluations are counted into `tested`. With `hits`, each sample's
  // nearest face too (hits[0, samples)).
  virtual void signed_errors(const SampleBlockView& block, SignFrom sign, double tile, Scratch& s, double* error,
                             std::uint64_t& tested, NearestHit* hits = nullptr) const = 0;
  // The triangle of a hit (as stored: its corners are the stored coordinates).
  virtual PreparedTriangle triangle(const NearestHit& hit, Scratch& s) const = 0;
  virtual double cell_size() const = 0;
  virtual std::uint64_t parts() const = 0;
  // Bricks read from disk so far (0 in memory): more than parts() means reloads.
  virtual std::uint64_t loads() const { return 0; }
  // A sort key for points that need the same part of the index (bricks: their brick's
  // place in the index's walk of the brick lattice); 0 when there is only one part.
  virtual std::uint64_t locality(const Vec3&) const { return 0; }
  virtual std::uint64_t memory_bytes() const = 0;
};

// The samples of a block of consecutive pivot faces (store order), as sample_block gives
// them: face f's samples are samples[face_begin[f], face_begin[f + 1]).
struct SampleBlockView {
  const StoredTriangle* faces = nullptr;  // null for points that are no face's samples (vertices)
  std::size_t count = 0;                 // faces
  const Sample* samples = nullptr;
  const std::uint32_t* face_begin = nullptr;  // count + 1 entries
  const Vec3* normals = nullptr;         // per face: cross(v1 - v0, v2 - v0), not normalised
  bool lattice = false;                  // scan conversion: each face's samples row after row of j
  double h = 0;                          // the lattice spacing
  // For a view of points only: per point, where to start its query (a face near it); each
  // point is then settled by its own query from there.
  const NearestIndex::Hint* starts = nullptr;
};

// Points located at once through the engine (each a "face" of one sample with its own
// normal for the sign; the engine reads no triangle of such a view): the centroids and
// midpoints of the certified bound.
struct PointBatch {
  std::vector<Sample> points;
  std::vector<Vec3> normals;  // per point: the pivot's normal there, not normalised
  std::vector<std::uint32_t> begin;
  std::vector<double> error;     // after locate: signed errors
  std::vector<NearestHit> hits;  // and nearest faces
  std::vector<NearestIndex::Hint> starts;  // all points' or none
  void clear() {
    points.clear();
    normals.clear();
    starts.clear();
  }
  void add(const Vec3& p, const Vec3& normal) {
    points.push_back(Sample{p, 0.0, -1, -1});
    normals.push_back(normal);
  }
  // A point whose query starts from a face near it (the hit `near`'s).
  void add(const Vec3& p, const Vec3& normal, const NearestHit& near) {
    add(p, normal);
    starts.push_back(NearestIndex::Hint{near.part, near.local});
  }
  std::size_t size() const { return points.size(); }
  void locate(const NearestIndex& index, SignFrom sign, double tile, NearestIndex::Scratch& s, std::uint64_t& tested) {
    const std::size_t m = points.size();
    error.resize(m);
    hits.resize(m);
    if (m == 0) return;
    begin.resize(m + 1);
    for (std::size_t i = 0; i <= m; ++i) begin[i] = static_cast<std::uint32_t>(i);
    const SampleBlockView view{nullptr, m, points.data(), begin.data(), normals.data(), false, 0.0,
                               starts.size() == m ? starts.data() : nullptr};
    index.signed_errors(view, sign, tile, s, error.data(), tested, hits.data());
  }
};

// The whole store in one grid.
std::unique_ptr<NearestIndex> make_memory_index(const TriangleStore& store, double cell_factor = 1.0);
// Bricks on disk in `tmp` with an LRU cache of `cache_bytes` (brick_index.cpp): runs of places
// in `store`, which loads read, so it must outlive the index.
std::unique_ptr<NearestIndex> make_brick_index(const TriangleStore& store, double cell_factor, std::size_t cache_bytes,
                                               TempDir& tmp, const Control& ctl);
// Whether a mesh of `faces` triangles gets one grid within `budget` (kGridBuildBytesPerTriangle
// a triangle); make_index's choice, for the disk plan too.
inline bool index_fits_in_memory(std::uint64_t faces, std::uint64_t budget) {
  return faces * kGridBuildBytesPerTriangle <= budget;
}
// One grid if it fits `budget`, else bricks.
std::unique_ptr<NearestIndex> make_index(const TriangleStore& store, double cell_factor, std::size_t budget, TempDir& tmp,
                                         const Control& ctl);

}  // namespace metro
