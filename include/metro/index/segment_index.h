#pragma once
// SegmentIndex: the nearest of a set of segments (a mesh's feature edges) to a point, by a
// bounding-volume hierarchy over the segments' boxes, with exact point-segment distances
// in double. Deterministic: the tree depends only on the segments and their order, and a
// query's walk only on the tree, so that every thread and run gives the same answer. Of
// segments at the same distance (the edges meeting at the nearest vertex), the one most
// parallel to the query's direction, if it has one, then the first in order: the edge that
// corresponds, as the paper's angles between corresponding feature edges want.

#include <cstdint>
#include <vector>

#include "metro/core/vec.h"
#include "metro/ingest/feature_edges.h"

namespace metro {

// The distance from p to the segment [a, b]: to the projection clamped to the segment, the
// ends themselves when it is clamped (not a + 1 (b - a), which could miss b by a rounding).
double point_segment(const Vec3& p, const Vec3& a, const Vec3& b);

class SegmentIndex {
public:
  explicit SegmentIndex(std::vector<FeatureSegment> segments);
  struct Hit {
    double distance = INFINITY;
    std::uint32_t segment = 0;  // index into segments()
    double cos = 0;             // |cos| of the segment's angle with the query's direction (0 without one)
  };
  // The nearest segment to p (distance INFINITY if there are none), ties to the one most
  // parallel to `dir` (zero: none). Thread-safe.
  Hit nearest(const Vec3& p, const Vec3& dir = Vec3()) const;
  const std::vector<FeatureSegment>& segments() const { return segments_; }
  // What a segment costs in the index (for the memory plan): itself, its place and its share
  // of the nodes.
  static constexpr std::uint64_t kBytesPerSegment = sizeof(FeatureSegment) + 4 + 2 * 56;

private:
  // A leaf (count > 0) holds order_[first, first + count); an inner node's children are
  // the next node and `right`.
  struct Node {
    Box3 box;
    std::uint32_t first = 0, count = 0, right = 0;
  };
  void build(std::uint32_t first, std::uint32_t count, const std::vector<Vec3>& mid);
  std::vector<FeatureSegment> segments_;
  std::vector<std::uint32_t> order_;
  std::vector<Node> nodes_;
};

}  // namespace metro
