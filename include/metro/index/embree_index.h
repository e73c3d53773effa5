#pragma once
// EmbreeIndex: the oracle that metro's own index is held against (--verify and the tests).
// Embree 3's BVH with rtcPointQuery over a user geometry whose bounds are the triangles'
// double-precision boxes rounded outwards to float, and whose point-query callback is the
// same exact distance (point_triangle.h) the grid uses, shrinking the query radius as it
// goes (Embree's closest-point tutorial, in double).
//
// Thread-safety: nearest() may be called from many threads at once.

#include <cstdint>
#include <memory>
#include <vector>

#include "metro/index/face_grid.h"
#include "metro/ingest/ingest.h"

namespace metro {

class EmbreeIndex {
public:
  explicit EmbreeIndex(const std::vector<StoredTriangle>& triangles);
  ~EmbreeIndex();
  EmbreeIndex(const EmbreeIndex&) = delete;
  EmbreeIndex& operator=(const EmbreeIndex&) = delete;

  // The nearest triangle (ties: lowest face id); `local` is the index in `triangles`.
  NearestHit nearest(const Vec3& p) const;
  std::size_t size() const { return tris_.size(); }

private:
  struct Impl;
  std::vector<GridTriangle> tris_;
  std::vector<std::uint32_t> ids_;
  std::unique_ptr<Impl> impl_;
  friend struct EmbreeCallbacks;
};

}  // namespace metro
