#pragma once
// Every referenced pivot vertex evaluated against the other mesh (SPEC.md, "Vertices"): its
// distance enters the side's maxima, signed with the pivot's angle-weighted pseudo-normal
// at the vertex (or the reference's at the nearest point), with no weight.

#include <cstddef>
#include <cstdint>

#include "compare/sample_filter.h"
#include "metro/compare/compare.h"
#include "metro/core/control.h"
#include "metro/core/temp_dir.h"
#include "metro/index/nearest_index.h"
#include "metro/ingest/triangle_store.h"

namespace metro {

// The pivot's vertices are its triangles' corners welded by exact coordinates (as the
// pseudo-normals of face_grid.h match faces), one of three ways:
// - table: in a hash table, when VertexTable's bytes a corner (vertex_pass.cpp) fit in
//   `memory`;
// - stream: else, when the store knows its order frame, in one pass over the store in
//   its order, each vertex given out once no face still to come can hold it
//   (vertex_stream.h), with no sort of the corners: the vertices that would stay open
//   longest spill to a sort when the window is full; with bricks the welded vertices (one
//   record each, not one a corner) are sorted on disk by their bricks' order first;
// - sort: else, or when the store's keys are out of order, by an external sort of the
//   corners in the Morton order of their positions (within `memory` bytes, spilling to
//   `tmp`).
// Each vertex's pseudo-normal is the sum, over its corners in store order (the face's
// place, then the corner), of the corner's angle times its face's unit normal: the same
// bits every way. With bricks (an index of more than one part) the vertices are taken in
// the order of their bricks in the index's walk (NearestIndex::locality), so that each
// brick is read about once. The vertices are then located in blocks of consecutive ones,
// through the index's engine, on all threads, but for those that one face proves below
// the thread's maxima of both signs (only the maxima are wanted: the same bits, in any
// order). `box` is the pivot's bounding box (the Morton keys' frame of the sort). A vertex
// that `filter` flags enters no maximum (it is still counted as evaluated).
// Deterministic: maxima and a count.
enum class VertexPath { table, stream, sort };
struct VertexPassResult {
  VertexMaxima maxima;
  VertexPath path = VertexPath::table;  // the way taken
  std::size_t window_peak = 0;          // the stream's most open vertices
  std::uint64_t spilled = 0;            // and its records spilled (VertexStream::spilled)
};
// Whether the hash table of a pivot of `faces` triangles fits `memory`: evaluate_vertices'
// choice, for the disk plan too.
bool vertices_fit_in_memory(std::uint64_t faces, std::size_t memory);
VertexPassResult evaluate_vertices(const TriangleStore& pivot, const Box3& box, const NearestIndex& index,
                                   SignFrom sign, double tile, std::size_t memory, TempDir& tmp, const Control& ctl,
                                   const char* what, const SampleFilter& filter = SampleFilter());
// One way asked for (tests); the stream still gives way to the sort as above.
VertexPassResult evaluate_vertices_by(VertexPath path, const TriangleStore& pivot, const Box3& box,
                                      const NearestIndex& index, SignFrom sign, double tile, std::size_t memory,
                                      TempDir& tmp, const Control& ctl, const char* what,
                                      const SampleFilter& filter = SampleFilter());

}  // namespace metro
