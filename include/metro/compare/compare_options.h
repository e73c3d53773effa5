#pragma once
// The options of a comparison (`metro A B`), as SPEC.md lists them. Units: `step` is a
// percentage of the pivot's bounding-box diagonal; `max_error` is in model units.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "metro/core/side.h"
#include "metro/io/mesh_reader.h"

namespace metro {

enum class ColorMode { vertex, texture, signed_texture, upper };  // upper: queries only
enum class Verbosity { quiet, normal, verbose };

// The certified bound's default tolerance, % of the pivot's diagonal (1e-4 x diagonal).
constexpr double kDefaultBoundTolerance = 0.01;

struct CompareOptions {
  std::string mesh_a;  // the pivot: sampled
  std::string mesh_b;  // distances to it
  double step = 0.1;                     // -l, % of A's bbox diagonal
  std::optional<std::uint64_t> samples;  // -n: target count (sets the step)
  bool montecarlo = false;               // -r
  bool symmetric = false;                // -s
  double crease_angle = 30;              // -a, degrees
  double grid_max_edge = 4;              // --grid-max-edge: how range images are read (ReadOptions)
  // Each mesh read through a matrix (--transform-a/-b, or its placement in --align's file).
  std::optional<Transform> transform_a, transform_b;
  std::vector<std::string> align_notes;  // inputs --align's file does not name (warnings)
  std::optional<double> max_error;       // -e
  // Partial overlap (docs/cli.md): samples farther than max_distance (model units; with
  // max_distance_percent, % of the side's pivot's diagonal), and with ignore_boundary
  // those whose nearest point lies on a boundary edge of the other mesh, are counted apart
  // and left out of every figure.
  std::optional<double> max_distance;    // --max-distance D or D%
  bool max_distance_percent = false;
  bool ignore_boundary = false;          // --ignore-boundary
  // --feature-edges: the distance between the meshes' feature edges (feature_side.h).
  bool feature_edges = false;
  bool filtered() const { return max_distance.has_value() || ignore_boundary; }
  ColorMode color_mode = ColorMode::vertex;  // -b, -bs
  bool color_mode_given = false;
  bool text_only = false;                // -t
  Verbosity verbosity = Verbosity::normal;  // -q, -v
  std::string output;                    // -o RUN.h5
  bool resume = false;                   // --resume
  std::uint64_t memory_limit = 0;        // --memory-limit (0: the default)
  unsigned threads = 0;                  // --threads (0: all cores)
  std::uint64_t seed = 0;                // --seed
  std::uint64_t verify = 0;              // --verify N
  bool bounds = true;                    // --no-bounds turns the certified upper bound off
  double bound_tolerance = kDefaultBoundTolerance;  // --bound-tolerance, % of the pivot's diagonal
  std::string json;                      // --json PATH, "-" = stdout
  std::string color;                     // --color PATH.ply (or .obj in the texture modes)
  std::string html;                      // --html PATH
  std::uint64_t html_faces = 1000000;    // --html-faces N
  SignFrom sign_from = SignFrom::pivot;  // --sign-from
  std::string tmp_dir;                   // --tmp-dir
  bool progress = true;                  // --no-progress turns the bar off
  bool progress_lines = false;           // --progress lines: a line per phase and per 10%
  double cell_factor = 2.0;              // --cell-factor: grid cell = factor x mean edge (tuning)
  std::uint64_t max_valence = 4096;      // --max-valence: most faces at a vertex of a mesh measured against (0: any)
  bool check_groups = false;             // tests: every group answer rechecked by its own query

  // The command line as typed, for the run file.
  std::vector<std::string> argv;
};

}  // namespace metro
