#pragma once
// A mesh's feature edges (the paper's §4 measure, --feature-edges): every edge of its
// triangle store whose two faces meet at a dihedral angle over the crease angle (their
// normals, of a consistent orientation, at least that far apart), every boundary edge
// (one face) and every non-manifold edge (three faces or more), as one_star counts them
// for the statistics; faces are matched by their corners' exact coordinates, as the
// pseudo-normals are, so that a soup (STL) has the edges of its surface too.
//
// The triangles' half-edges go through an external sort keyed by the Morton code of their
// edge's midpoint, then their ends (bounded by `memory_bytes`, on disk beyond it), and the
// edges come out in that order, which is the same whatever the budget: the figures and the
// rows built on them are too.

#include <cstdint>
#include <functional>
#include <vector>

#include "metro/core/control.h"
#include "metro/core/temp_dir.h"
#include "metro/core/vec.h"
#include "metro/ingest/triangle_store.h"

namespace metro {

// An edge, its ends in lexicographic order (a < b).
struct FeatureSegment {
  Vec3 a, b;
};

// Edges handed to `visit` at a time.
constexpr std::size_t kFeatureBlock = std::size_t(1) << 16;

// visit(block) for the feature edges of `store`, in blocks of at most kFeatureBlock, in the
// Morton order of their midpoints (in the store's order frame, else its box), ties by their
// ends. Edges of zero length are not features. Returns their count.
std::uint64_t for_each_feature_edge(const TriangleStore& store, double crease_angle, std::size_t memory_bytes,
                                    TempDir& scratch, const Control& control,
                                    const std::function<void(const std::vector<FeatureSegment>&)>& visit);

// Bytes of a half-edge record of the sort (for the memory plan).
std::size_t feature_record_bytes();

}  // namespace metro
