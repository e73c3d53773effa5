#pragma once
// colorize: the error on the pivot mesh, from a run file (the paper's "Metro Output").
//  - vertex: per-vertex colour = mean error of the incident faces (each face's error the
//    area-weighted mean |e| of its samples), a PLY with red/green/blue and a `quality`
//    property holding the value. Vertices of no sampled face are grey, quality 0.
//  - texture / signed-texture: one texel per raster sample in PNG atlas pages, with the
//    mesh and its UVs as OBJ+MTL+PNG or PLY with `TextureFile` comments (texture.cpp).
// The colour scale's top is --max-error when given (so that two runs compare), else the
// side's maximal error. Everything streams: memory does not grow with the mesh.

#include <array>
#include <cstdint>
#include <optional>
#include <string>

#include "metro/compare/compare_options.h"
#include "metro/core/control.h"
#include "metro/core/paths.h"

namespace metro {

class RunFile;
struct RunSummary;

// The pivot mesh of a run's side: `mesh` if given, else the one the run file names, which
// must exist with the size it had (ParseError, MismatchError).
std::string run_pivot_path(const RunSummary& s, Side side, const std::string& mesh);
// A pivot read again must have the faces the run sampled: MismatchError (exit 4) once more
// than `expected` are `seen`, or, at the `end`, fewer.
void check_pivot_faces(const std::string& mesh, std::uint64_t seen, std::uint64_t expected, bool end);

// The ramp of unsigned errors, t = e / top clamped to [0, 1]: blue (0), cyan, green,
// yellow, red (1).
std::array<std::uint8_t, 3> error_color(double e, double top);
// Signed errors, t = e / top clamped to [-1, 1]: red (-1), green (0), blue (+1) — the
// paper's Figure 7.
std::array<std::uint8_t, 3> signed_error_color(double e, double top);

struct ColorizeOptions {
  Side side = Side::forward;
  std::string out;
  ColorMode mode = ColorMode::vertex;
  std::optional<double> max_error;
  std::string mesh;  // the pivot, if not where the run file says
  std::uint64_t memory = std::uint64_t(256) << 20;
  std::string tmp_dir;
  bool partial = false;  // colour an unfinished side from its committed chunks
};

void colorize(const RunFile& run, const ColorizeOptions& options, const Control& ctl = Control());

// compare's --color / -b / -bs: the same files, straight after the run.
void write_visual_outputs(const CompareOptions& o, const RunFile& run, std::uint64_t memory, const Control& ctl);


}  // namespace metro
