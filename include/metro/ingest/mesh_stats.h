#pragma once
// MeshStats: Metro's "Mesh info" (the top of the paper's Figure 4), every MESH key of
// SPEC.md and a few more. Definitions (docs/algorithms.md, "Mesh statistics"):
// - faces: triangles after fan triangulation; vertices: as stored in the file (STL: the
//   distinct corner positions).
// - degenerate_faces: exactly zero area in double from the stored coordinates (repeated
//   indices included). duplicate_faces: faces whose sorted vertex triple repeats an
//   earlier face's (one per extra copy).
// - edges are undirected vertex pairs of non-degenerate-index faces; boundary: used by
//   one face, non-manifold: by more than two; misoriented edges: directed vertex pairs used
//   by more than one face (neighbours wound against each other).
// - closed: faces and no boundary edge. manifold: no non-manifold edge and every vertex's star is a
//   single fan. orientable: the faces admit an orientation in which every two-face edge is
//   traversed both ways (non-manifold edges impose nothing).
// - volume: divergence theorem, only when closed, edge-manifold and consistently oriented
//   (no misoriented edge); otherwise absent (JSON null).
// - bbox, diagonal, diameter over referenced vertices; diameter = that of an approximate
//   minimal bounding sphere (EPOS-13 extremal points, then Ritter growth).
// - components: faces joined through shared edges.
// - feature_edge_length: total length of boundary, non-manifold and crease edges, a crease
//   being a two-face edge whose normals make an angle >= crease_angle (degrees).

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "metro/core/vec.h"

namespace metro {

struct MeshStats {
  std::string file;
  std::string format;
  std::uint64_t vertices = 0;
  std::uint64_t faces = 0;
  std::uint64_t unreferenced_vertices = 0;
  std::uint64_t degenerate_faces = 0;
  std::uint64_t duplicate_faces = 0;
  double area = 0;
  std::optional<double> volume;
  Box3 bbox;
  double bbox_diagonal = 0;
  double diameter = 0;
  std::uint64_t components = 0;
  bool orientable = true;
  bool edge_manifold = true;
  bool vertex_manifold = true;
  bool manifold = true;
  bool closed = true;
  std::uint64_t edges = 0;
  std::uint64_t boundary_edges = 0;
  std::uint64_t non_manifold_edges = 0;
  std::uint64_t misoriented_edges = 0;
  std::uint64_t non_manifold_vertices = 0;
  double feature_edge_length = 0;
  double crease_angle = 30;
  bool float_coordinates = false;  // every coordinate is exactly a float32
  // The most faces (with three distinct corners) at one vertex, and that vertex (the
  // first such in index order): a polygon of many corners is a fan of slivers at its
  // first corner, which no spatial index can separate (not in the JSON; --max-valence).
  std::uint64_t max_vertex_faces = 0;
  std::uint64_t busiest_vertex = 0;
  // The 16 numbers (row-major) of the matrix the mesh was read through (--transform-a/-b,
  // --align), empty when none: set by the comparison, not by the ingest (nor serialized).
  std::vector<double> transform;

  // The MESH object of SPEC.md (plus the extra keys above).
  std::string to_json(int indent = 2) const;
  // A lossless "key value" text form, for the ingest cache of a resumable run.
  std::string serialize() const;
  static MeshStats deserialize(const std::string& text);
};

// The aligned "Mesh info" table for one or two meshes side by side (Figure 4).
std::string stats_table(const MeshStats* a, const MeshStats* b);

}  // namespace metro
