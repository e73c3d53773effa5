#pragma once
// Ingest: one streaming pass over a mesh file and a few external sorts that give
//  - its MeshStats (every statistic of `metro stats`), and
//  - optionally a TriangleStore: the triangles with their coordinates inline, in the Morton
//    order of their centroids, ready to be sampled chunk by chunk (pivot) or bucketed into
//    a spatial index (the other mesh).
// in memory bounded by `memory_bytes`, whatever the size of the file. It is the classic
// out-of-core dereferencing of Lindstrom ("Out-of-core simplification of large polygonal
// models", 2000) and Isenburg & Gumhold (2003): corners are sorted by vertex index and
// joined with the vertex list, then sorted back by face; topology comes from sorting the
// corners' stars by vertex; components and orientability from disk-backed union-find.
// Everything in memory when it fits: the same code, the same results.
//
// Cost: O(F log F) time; O(F) temporary disk space (about 200 bytes a triangle at the
// peak) in `scratch` when the mesh does not fit the budget.
// Throws ParseError (bad input), InputError (more than 2^31 - 2 triangles), IoError
// (temporary files), Interrupted (Control's cancel flag).

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "metro/core/control.h"
#include "metro/core/morton.h"
#include "metro/ingest/mesh_stats.h"
#include "metro/core/temp_dir.h"
#include "metro/core/vec.h"
#include "metro/ingest/triangle_store.h"

namespace metro {

struct IngestOptions {
  // Budget of the whole ingest, buffers and sorts included.
  std::size_t memory_bytes = std::size_t(256) << 20;
  double crease_angle = 30;  // degrees
  bool build_store = false;
  // Where the store goes if it is larger than store_memory_max ("" = in the scratch dir).
  std::string store_path;
  std::size_t store_memory_max = std::size_t(128) << 20;
  // Keep the store on disk even when it would fit in memory (tests of the disk path).
  bool force_store_file = false;
  bool force_sorted_stars = false;  // the stars through their external sort even when they fit in memory (tests)
  // Not in memory, every star through the sort, none in the star window (tests); the star
  // window's lag and memory (0: from the budget; tests).
  bool no_star_window = false;
  std::uint64_t star_window = 0;
  std::size_t star_window_bytes = 0;
  // The corners outside the vertex window through their two sorts even when they outgrow
  // the first one's memory, instead of by vertex ranges, and the ranges' memory (0: from
  // the budget; tests).
  bool no_vertex_ranges = false;
  std::size_t vertex_range_bytes = 0;
  // By vertex ranges with the stars not in memory, the vertices keep their file's numbers
  // instead of being numbered in the order of their first reference (tests).
  bool no_renumbering = false;
};

// Seconds of each stage of an ingest (the JSON's timing.ingest): reading the file into the
// vertex file and the corners' sort (decode); each corner given its vertex's coordinates
// (dereference); the faces' area, volume and topology records (faces); the stars, edges
// and duplicates (edges); the connected components and the bounding sphere (components);
// the Morton-ordered triangle store (store).
struct IngestTiming {
  double decode = 0, dereference = 0, faces = 0, edges = 0, components = 0, store = 0;
  std::uint64_t corners_in_window = 0;  // of an indexed mesh: dereferenced with no sort (vertex_window.h)
  std::uint64_t stars_in_window = 0;    // star records settled in the faces' pass, with no sort (star_window.h)
  std::uint64_t vertex_ranges = 0;      // the dereference's vertex ranges (vertex_ranges.h), 0 for the sorts
  double total() const { return decode + dereference + faces + edges + components + store; }
};

struct IngestResult {
  MeshStats stats;
  std::unique_ptr<TriangleStore> store;  // with build_store
  IngestTiming timing;                   // zeros when taken from a resume's cache
};

IngestResult ingest_mesh(const std::string& path, const IngestOptions& options, TempDir& scratch,
                         const Control& control = Control());

// Streams the triangles of a mesh in file order, each with its face index, its corners'
// vertex indices (for a soup, 3 f + k: soups have no shared vertices) and coordinates,
// dereferenced in bounded memory as the ingest does. For outputs that follow the input
// mesh's numbering (colour and texture files).
using FaceVisitor = std::function<void(std::uint32_t face, const Face& vertices, const Triangle& corners)>;
void stream_faces(const std::string& path, std::size_t memory_bytes, TempDir& scratch, const Control& control,
                  const FaceVisitor& visit);

// Morton code (21 bits an axis) of p in box: the store's order. (Inline: the vertex
// stream takes one a face and one a vertex.)
inline std::uint64_t morton_key(const Vec3& p, const Box3& box) {
  std::uint64_t q[3];
  for (int a = 0; a < 3; ++a) {
    const double ext = box.hi[a] - box.lo[a];
    const double t = ext > 0 ? (p[a] - box.lo[a]) / ext : 0.0;
    const double s = std::floor(t * 2097152.0);
    q[a] = static_cast<std::uint64_t>(std::clamp(s, 0.0, 2097151.0));
  }
  return morton3(q[0], q[1], q[2]);
}

// Whether an ingest under `memory_bytes` sorts the stars of a mesh of `faces` faces and
// `vertices` vertices on disk (else it makes them in memory): what the disk plan asks.
bool ingest_sorts_stars(std::uint64_t faces, std::uint64_t vertices, std::size_t memory_bytes);

}  // namespace metro
