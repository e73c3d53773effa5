#pragma once
// The pivot mesh as the HTML report shows it (html_report.cpp): positions, triangles and
// each vertex's unsigned and signed error, within a budget of faces.
//  - A pivot of at most `max_faces` faces is shown whole: a vertex's error is the mean of
//    its sampled faces' mean |e| (the --color PLY's), its signed error the mean of their
//    signed means.
//  - A larger one is simplified by vertex clustering (Rossignac & Borrel 1993) on a grid
//    whose cell is chosen from the area so that about max_faces / 2 clusters remain: a
//    cluster is the mean of its vertices, a face is kept when its corners fall in three
//    clusters (once). A cluster's error is the worst of its faces' (faces/max: every |e|
//    evaluated there), its signed error the sample of largest |e| in its cell. The mesh
//    is streamed (each vertex's cluster kept in memory, or past a quarter of the budget
//    in a mapped temporary file; the clusters in memory); the cell grows until the faces
//    fit.
// Errors are NaN where nothing was sampled (grey in the page).

#include <cstdint>
#include <string>
#include <vector>

#include "metro/core/control.h"
#include "metro/run/run_file.h"

namespace metro::detail {

struct HtmlMesh {
  std::vector<float> positions;      // 3 per vertex
  std::vector<std::uint32_t> index;  // 3 per triangle
  std::vector<float> error, signed_error;  // per vertex
  std::uint64_t source_faces = 0, source_vertices = 0;
  bool simplified = false;
  double cell = 0;  // the clusters' cell (simplified)
};

// `memory`: the budget (the vertices' clusters go to a mapped file past a quarter of it).
HtmlMesh html_mesh(const RunFile& run, const RunSummary& sum, Side side, const std::string& mesh, std::uint64_t max_faces,
                   std::uint64_t memory, const std::string& tmp_dir, const Control& ctl);

}  // namespace metro::detail
