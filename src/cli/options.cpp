#include <boost/program_options.hpp>
#include <cmath>
#include <fstream>
#include <sstream>
#include <thread>
#include <tuple>

#include "cli.h"
#include "metro/accumulate/percentiles.h"
#include "metro/core/error.h"
#include "metro/io/alignment.h"
#include "metro/io/input_file.h"
#include "metro/core/memory_budget.h"
#include "metro/core/version.h"
#include "metro/sampling/sample_columns.h"

namespace po = boost::program_options;

namespace metro::cli {

namespace {

// Metro's style: short options take glued values (-l0.5, -a45, -e0.01) or the next
// argument; short flags are never grouped, so that -bs is the signed texture (SPEC.md);
// long options are never abbreviated.
constexpr int kStyle = (po::command_line_style::default_style & ~po::command_line_style::allow_sticky &
                        ~po::command_line_style::allow_guessing);

std::uint64_t parse_count(const std::string& text, const std::string& option, std::uint64_t min) {
  std::uint64_t v = 0;
  double d = 0;
  if (!parse_uint64(text, v)) {
    // 8.7e6 and the like, when they are whole numbers.
    if (!parse_double(text, d) || !(d >= 0) || d != std::floor(d) || d > 1.8e19)
      throw UsageError("invalid value '" + text + "' for " + option + " (expected a whole number)");
    v = static_cast<std::uint64_t>(d);
  }
  if (v < min) throw UsageError(option + " must be at least " + std::to_string(min) + " (got " + text + ")");
  return v;
}

double checked(double v, const std::string& option, double lo, double hi, bool lo_open) {
  if (!std::isfinite(v) || v < lo || v > hi || (lo_open && v == lo)) {
    std::ostringstream m;
    m << option << " must be " << (lo_open ? "> " : ">= ") << lo;
    if (std::isfinite(hi)) m << " and <= " << hi;
    m << " (got " << v << ")";
    throw UsageError(m.str());
  }
  return v;
}

po::variables_map run_parser(const std::vector<std::string>& args, const po::options_description& desc,
                             const po::positional_options_description& pos) {
  po::variables_map vm;
  try {
    po::store(po::command_line_parser(args).options(desc).positional(pos).style(kStyle).run(), vm);
    po::notify(vm);
  } catch (const po::error& e) {
    throw UsageError(e.what());
  }
  return vm;
}

std::string mib(std::uint64_t b) { return format_size(b); }

}  // namespace

std::string compare_help() {
  std::ostringstream h;
  h << "Usage: metro A B [options]        (also: metro compare A B [options])\n"
       "       metro stats FILE [--json PATH|-]\n"
       "       metro query RUN.h5 summary|histogram|colorize|region|above|report [options]\n"
       "A mesh (A, B or FILE) may be - : standard input (one of them; no --resume).\n"
       "\n"
       "Measures the distance from mesh A (the pivot, which is sampled) to mesh B, the way\n"
       "Metro (Cignoni, Rocchini, Scopigno 1998) defines it: maximal, mean and RMS error,\n"
       "signed (E+ for B outside A, E- inside) and unsigned, the volumes of difference and\n"
       "both meshes' statistics. Inputs: PLY, OFF, OBJ, STL, OpenInventor 2.x, raw.\n"
       "\n"
       "Sampling:\n"
       "  -l#, --step PCT           scan-conversion step, % of A's bbox diagonal [0.1]\n"
       "  -n#, --samples N          target sample count on A (sets the step; with -s, per side)\n"
       "  -r,  --montecarlo         area-proportional random sampling instead of scan conversion\n"
       "  -s,  --symmetric          also sample B against A and report the Hausdorff distance\n"
       "       --seed N             seed of every random choice [0]\n"
       "       --sign-from pivot|reference\n"
       "                            sign by A's normal (Metro) or B's pseudo-normal [pivot]\n"
       "Report:\n"
       "  -a#, --crease-angle DEG   feature-edge angle (edge-length statistic, --feature-edges) [30]\n"
       "       --feature-edges      also the distance between the meshes' feature edges (edges\n"
       "                            over -a, and borders) and their angle (paper section 4)\n"
       "       --grid-max-edge F    a range image's triangles longer than F x its median grid\n"
       "                            edge are dropped (depth jumps); 0 keeps them all [4]\n"
       "       --transform-a M      read A through the 4x4 matrix M: 16 numbers, row-major,\n"
       "                            or @FILE holding them (--transform-b: B's)\n"
       "       --align FILE         place A and B as FILE registers them: a Stanford .conf or\n"
       "                            a MeshLab .mlp, each input found by its file name\n"
       "  -q,  --quiet              terse report\n"
       "  -v,  --verbose            adds seconds, samples/s and faces tested per sample\n"
       "       --json PATH          machine-readable report (- = stdout)\n"
       "       --verify N           recheck N random samples a side with Embree [0]\n"
       "       --bound-tolerance PCT\n"
       "                            largest gap between max and its certified upper bound,\n"
       "                            % of the pivot's bbox diagonal [0.01]\n"
       "       --no-bounds          no certified upper bound (\"upper\": null)\n"
       "Partial overlap (a scan against a whole; the certified bound is then off):\n"
       "       --max-distance D     samples farther than D (model units, or D% of the\n"
       "                            pivot's bbox diagonal) are counted apart, out of the figures\n"
       "       --ignore-boundary    so are samples whose nearest point is on a boundary edge\n"
       "                            of the other mesh\n"
       "Visual outputs:\n"
       "       --color PATH         A coloured by the error: PLY per vertex, or with -b/-bs\n"
       "                            a textured OBJ (+MTL+PNG) or PLY\n"
       "  -b,  --texture            error texture, one texel per raster sample\n"
       "  -bs, --signed-texture     signed error texture: 0 green, negative red, positive blue\n"
       "  -e#, --max-error E        top of the colour scale and histogram [the data's max]\n"
       "       --html PATH          a self-contained web page: figures, histograms, the pivot\n"
       "                            coloured by the error in 3-D, the worst regions\n"
       "       --html-faces N       faces shown in the page; a larger pivot is simplified [1M]\n"
       "  -t,  --text-only          no visual outputs\n"
       "Large inputs and run files:\n"
       "  -o,  --output RUN.h5      keep every sample in an HDF5 run file (metro query reads it)\n"
       "       --resume             continue an interrupted run on RUN.h5 (none yet: start it)\n"
       "       --memory-limit SIZE  working-set budget, e.g. 512M, 4G ["
    << mib(default_memory_limit())
    << ", half of RAM]\n"
       "       --tmp-dir DIR        temporary files [beside RUN.h5, else $TMPDIR or /tmp]\n"
       "       --threads N          worker threads [all cores: "
    << std::max(1u, std::thread::hardware_concurrency())
    << "]\n"
       "       --progress MODE      bar (drawn only when stderr is a terminal), lines (a line per\n"
       "                            phase and per 10% on stderr, for batch logs) or none [bar]\n"
       "       --no-progress        the same as --progress none\n"
       "       --cell-factor F      grid cell size in mean edge lengths of the other mesh [2]\n"
       "       --max-valence N      most faces at one vertex of a mesh measured against; a\n"
       "                            polygon of many corners is a fan of slivers [4096, 0: any]\n"
       "  -h,  --help               this text\n"
       "       --version            metro's version and its libraries'\n"
       "\n"
       "Examples:\n"
       "  metro bunny.ply bunny_res3.ply -s                 both directions, Hausdorff distance\n"
       "  metro -v mesh.iv meshcomp.iv -l0.5 -a45           the paper's example\n"
       "  metro scan.ply simplified.ply -n1000000 --json report.json --color err.ply -e0.01\n"
       "  metro bunny.ply bunny_res3.ply -s --html report.html    (open it in a browser)\n"
       "  metro huge.ply coarse.ply -s -o run.h5 --memory-limit 1G   (resume with --resume)\n"
       "\n"
       "Exit codes: 0 done, 1 usage, 2 bad input mesh, 3 cannot write output,\n"
       "4 --resume mismatch, 130 interrupted (resumable).\n";
  return h.str();
}

std::string version_text() { return std::string("metro ") + version() + "\n" + library_versions(); }

namespace {

// The options of `metro A B` (their help is compare_help's text).
po::options_description compare_options() {
  po::options_description desc;
  // clang-format off
  desc.add_options()
    ("help,h", "")
    ("version", "")
    ("step,l", po::value<double>(), "")
    ("samples,n", po::value<std::string>(), "")
    ("montecarlo,r", "")
    ("symmetric,s", "")
    ("crease-angle,a", po::value<double>(), "")
    ("grid-max-edge", po::value<double>(), "")
    ("transform-a", po::value<std::string>(), "")
    ("transform-b", po::value<std::string>(), "")
    ("align", po::value<std::string>(), "")
    ("max-error,e", po::value<double>(), "")
    ("texture,b", "")
    ("signed-texture", "")
    ("text-only,t", "")
    ("quiet,q", "")
    ("verbose,v", "")
    ("output,o", po::value<std::string>(), "")
    ("resume", "")
    ("memory-limit", po::value<std::string>(), "")
    ("threads", po::value<std::string>(), "")
    ("seed", po::value<std::string>(), "")
    ("verify", po::value<std::string>(), "")
    ("bound-tolerance", po::value<double>(), "")
    ("no-bounds", "")
    ("max-distance", po::value<std::string>(), "")
    ("ignore-boundary", "")
    ("feature-edges", "")
    ("json", po::value<std::string>(), "")
    ("color", po::value<std::string>(), "")
    ("html", po::value<std::string>(), "")
    ("html-faces", po::value<std::string>(), "")
    ("sign-from", po::value<std::string>(), "")
    ("tmp-dir", po::value<std::string>(), "")
    ("no-progress", "")
    ("progress", po::value<std::string>(), "")
    ("cell-factor", po::value<double>(), "")
    ("max-valence", po::value<std::string>(), "")
    ("meshes", po::value<std::vector<std::string>>(), "");
  // clang-format on
  return desc;
}

// --max-distance D|D% and --ignore-boundary. The certified bound covers the whole surface,
// not the part left in the figures: it is off with them (docs/cli.md).
void partial_overlap(const po::variables_map& vm, CompareOptions& o) {
  o.ignore_boundary = vm.count("ignore-boundary");
  if (vm.count("max-distance")) {
    std::string d = vm["max-distance"].as<std::string>();
    o.max_distance_percent = !d.empty() && d.back() == '%';
    if (o.max_distance_percent) d.pop_back();
    double v = 0;
    if (!parse_double(d, v))
      throw UsageError("invalid value '" + vm["max-distance"].as<std::string>() +
                       "' for --max-distance (expected a distance, or a percentage such as 1%)");
    o.max_distance = checked(v, "--max-distance", 0, o.max_distance_percent ? 100 : INFINITY, false);
  }
  if (!o.filtered()) return;
  if (vm.count("bound-tolerance"))
    throw UsageError("--bound-tolerance has no use with --max-distance or --ignore-boundary (no certified bound)");
  o.bounds = false;
}

// --progress bar|lines|none.
void progress_mode(const std::string& mode, bool& progress, bool& lines) {
  if (mode != "bar" && mode != "lines" && mode != "none")
    throw UsageError("--progress must be bar, lines or none (got '" + mode + "')");
  progress = mode != "none";
  lines = mode == "lines";
}

// The visual outputs asked for must go together.
void check_visual_outputs(const CompareOptions& o) {
  if (o.text_only && (!o.color.empty() || o.color_mode_given || !o.html.empty()))
    throw UsageError("-t/--text-only asks for no visual outputs: drop --color, --html, -b and -bs, or -t");
  if (o.montecarlo && o.color_mode != ColorMode::vertex)
    throw UsageError("error textures need the raster of scan conversion: -b/-bs cannot go with -r/--montecarlo");
  if (!o.color.empty()) {
    auto ends = [&](const char* e) {
      std::string s = o.color;
      std::string x = e;
      return s.size() >= x.size() && s.compare(s.size() - x.size(), x.size(), x) == 0;
    };
    bool ply = ends(".ply") || ends(".PLY"), obj = ends(".obj") || ends(".OBJ");
    if (o.color_mode == ColorMode::vertex && !ply) throw UsageError("--color writes a PLY: give a path ending in .ply");
    if (o.color_mode != ColorMode::vertex && !ply && !obj)
      throw UsageError("a textured --color output is an .obj (with .mtl and .png) or a .ply");
  }
}

}  // namespace

// --transform-a/-b (16 numbers, or @FILE holding them) and --align FILE: each mesh's
// matrix. An input --align's file does not name is taken as in its frame, with a warning
// (a scan against the reconstruction the file registers it to); one that names neither
// input, or an input given a matrix twice, is a usage error.
void placements(const po::variables_map& vm, CompareOptions& o) {
  auto matrix = [&](const char* opt) {
    std::string v = vm[opt].as<std::string>();
    const std::string what = std::string("--") + opt;
    if (!v.empty() && v[0] == '@') {
      std::ifstream in(v.substr(1), std::ios::binary);
      if (!in) throw UsageError(what + ": cannot open " + v.substr(1));
      std::stringstream text;
      text << in.rdbuf();
      return Transform::parse(text.str(), what + " " + v.substr(1));
    }
    return Transform::parse(v, what);
  };
  if (vm.count("transform-a")) o.transform_a = matrix("transform-a");
  if (vm.count("transform-b")) o.transform_b = matrix("transform-b");
  if (!vm.count("align")) return;
  const std::string file = vm["align"].as<std::string>();
  const std::vector<Placement> all = read_alignment(file);
  int named = 0;
  for (auto [mesh, t, opt] : {std::tuple<const std::string&, std::optional<Transform>&, const char*>{
                                  o.mesh_a, o.transform_a, "--transform-a"},
                              {o.mesh_b, o.transform_b, "--transform-b"}}) {
    const Placement* p = placement_of(all, mesh);
    if (!p) {
      o.align_notes.push_back(mesh + " is not named in " + file + ": taken as already in its frame");
      continue;
    }
    ++named;
    if (t) throw UsageError(std::string(opt) + " and --align both place " + mesh + ": give one");
    t = p->transform;
  }
  if (named == 0)
    throw UsageError(file + ": --align names neither " + o.mesh_a + " nor " + o.mesh_b +
                     " (each input finds its placement by its file name)");
}

CompareOptions parse_compare(const std::vector<std::string>& raw) {
  // -bs is one option (the signed texture), not -b -s.
  std::vector<std::string> args;
  for (const auto& a : raw) args.push_back(a == "-bs" ? "--signed-texture" : a);

  const po::options_description desc = compare_options();
  po::positional_options_description pos;
  pos.add("meshes", -1);
  po::variables_map vm = run_parser(args, desc, pos);

  if (vm.count("help")) throw Exit{compare_help()};
  if (vm.count("version")) throw Exit{version_text()};

  CompareOptions o;
  o.argv = raw;
  auto meshes = vm.count("meshes") ? vm["meshes"].as<std::vector<std::string>>() : std::vector<std::string>{};
  if (meshes.size() != 2)
    throw UsageError(meshes.size() < 2 ? "two meshes are needed: metro A B [options] (see metro --help)"
                                       : "too many arguments: '" + meshes[2] + "' (metro A B [options])");
  o.mesh_a = meshes[0];
  o.mesh_b = meshes[1];

  if (vm.count("step")) o.step = checked(vm["step"].as<double>(), "-l/--step", 0, 100, true);
  if (vm.count("samples")) o.samples = parse_count(vm["samples"].as<std::string>(), "-n/--samples", 1);
  if (vm.count("step") && vm.count("samples")) throw UsageError("give either -l/--step or -n/--samples, not both");
  o.montecarlo = vm.count("montecarlo");
  o.symmetric = vm.count("symmetric");
  if (vm.count("crease-angle")) o.crease_angle = checked(vm["crease-angle"].as<double>(), "-a/--crease-angle", 0, 180, false);
  o.feature_edges = vm.count("feature-edges");
  if (vm.count("grid-max-edge"))
    o.grid_max_edge = checked(vm["grid-max-edge"].as<double>(), "--grid-max-edge", 0, 1e6, false);
  placements(vm, o);
  if (vm.count("max-error"))
    o.max_error = checked(vm["max-error"].as<double>(), "-e/--max-error", 0, INFINITY, true);
  if (vm.count("texture") && vm.count("signed-texture")) throw UsageError("give either -b or -bs, not both");
  if (vm.count("texture")) o.color_mode = ColorMode::texture;
  if (vm.count("signed-texture")) o.color_mode = ColorMode::signed_texture;
  o.color_mode_given = vm.count("texture") || vm.count("signed-texture");
  o.text_only = vm.count("text-only");
  if (vm.count("quiet") && vm.count("verbose")) throw UsageError("give either -q or -v, not both");
  if (vm.count("quiet")) o.verbosity = Verbosity::quiet;
  if (vm.count("verbose")) o.verbosity = Verbosity::verbose;
  if (vm.count("output")) {
    o.output = vm["output"].as<std::string>();
    if (o.output.empty()) throw UsageError("-o/--output needs a file name");
  }
  o.resume = vm.count("resume");
  if (o.resume && o.output.empty()) throw UsageError("--resume needs the run file: -o RUN.h5 --resume");
  if (vm.count("memory-limit")) {
    o.memory_limit = parse_size(vm["memory-limit"].as<std::string>(), "--memory-limit");
    if (o.memory_limit < kMinMemoryLimit)
      throw UsageError("--memory-limit must be at least " + format_size(kMinMemoryLimit) + " (got " +
                       vm["memory-limit"].as<std::string>() + ")");
  }
  if (vm.count("threads")) {
    std::uint64_t t = parse_count(vm["threads"].as<std::string>(), "--threads", 1);
    if (t > 1024) throw UsageError("--threads must be at most 1024");
    o.threads = static_cast<unsigned>(t);
  }
  if (vm.count("seed")) o.seed = parse_count(vm["seed"].as<std::string>(), "--seed", 0);
  if (vm.count("verify")) o.verify = parse_count(vm["verify"].as<std::string>(), "--verify", 0);
  // Below 1e-6 % of the diagonal, the subdivision would reach the coordinates' rounding.
  if (vm.count("bound-tolerance"))
    o.bound_tolerance = checked(vm["bound-tolerance"].as<double>(), "--bound-tolerance", 1e-6, 100, false);
  o.bounds = !vm.count("no-bounds");
  if (!o.bounds && vm.count("bound-tolerance")) throw UsageError("give either --bound-tolerance or --no-bounds, not both");
  partial_overlap(vm, o);
  if (vm.count("json")) {
    o.json = vm["json"].as<std::string>();
    if (o.json.empty()) throw UsageError("--json needs a path (or - for stdout)");
  }
  if (vm.count("color")) {
    o.color = vm["color"].as<std::string>();
    if (o.color.empty()) throw UsageError("--color needs a path");
  }
  if (vm.count("html")) {
    o.html = vm["html"].as<std::string>();
    if (o.html.empty()) throw UsageError("--html needs a path");
  }
  if (vm.count("html-faces")) {
    o.html_faces = parse_count(vm["html-faces"].as<std::string>(), "--html-faces", 1);
    if (o.html.empty()) throw UsageError("--html-faces goes with --html PATH");
  }
  if (vm.count("sign-from")) {
    std::string s = vm["sign-from"].as<std::string>();
    if (s == "pivot") o.sign_from = SignFrom::pivot;
    else if (s == "reference") o.sign_from = SignFrom::reference;
    else throw UsageError("--sign-from must be 'pivot' or 'reference' (got '" + s + "')");
  }
  if (vm.count("tmp-dir")) o.tmp_dir = vm["tmp-dir"].as<std::string>();
  o.progress = !vm.count("no-progress");
  if (vm.count("progress")) progress_mode(vm["progress"].as<std::string>(), o.progress, o.progress_lines);
  if (vm.count("cell-factor")) o.cell_factor = checked(vm["cell-factor"].as<double>(), "--cell-factor", 0.1, 16, false);
  if (vm.count("max-valence")) o.max_valence = parse_count(vm["max-valence"].as<std::string>(), "--max-valence", 0);

  check_visual_outputs(o);
  return o;
}

std::string stats_help() {
  return "Usage: metro stats FILE [--json PATH|-] [-a DEG] [--memory-limit SIZE] [--tmp-dir DIR]\n"
         "\n"
         "Prints Metro's \"Mesh info\" of FILE: vertices, triangles, unreferenced vertices,\n"
         "degenerate and duplicate faces, area, volume (closed and oriented meshes only),\n"
         "bounding box and its diagonal, approximate diameter, connected components,\n"
         "orientable, 2-manifold, closed, boundary and non-manifold edges, total length of\n"
         "the feature edges. Works in bounded memory on files larger than RAM.\n"
         "\n"
         "  --json PATH               the MESH object of SPEC.md (- = stdout, then no table)\n"
         "  -a#, --crease-angle DEG   feature-edge angle [30]\n"
         "  --grid-max-edge F         a range image's triangles longer than F x its median grid\n"
         "                            edge are dropped; 0 keeps them all [4]\n"
         "  --memory-limit SIZE       working-set budget [half of RAM]\n"
         "  --tmp-dir DIR             temporary files [$TMPDIR or /tmp]\n"
         "  --progress bar|lines|none a bar on a terminal, a line per phase and per 10%, or none\n"
         "  --no-progress             no progress bar\n"
         "\n"
         "Example:\n"
         "  metro stats bun_zipper.ply --json -\n";
}

StatsArgs parse_stats(const std::vector<std::string>& args) {
  po::options_description desc;
  // clang-format off
  desc.add_options()
    ("help,h", "")
    ("json", po::value<std::string>(), "")
    ("crease-angle,a", po::value<double>(), "")
    ("grid-max-edge", po::value<double>(), "")
    ("memory-limit", po::value<std::string>(), "")
    ("tmp-dir", po::value<std::string>(), "")
    ("no-progress", "")
    ("progress", po::value<std::string>(), "")
    ("file", po::value<std::vector<std::string>>(), "");
  // clang-format on
  po::positional_options_description pos;
  pos.add("file", -1);
  po::variables_map vm = run_parser(args, desc, pos);
  if (vm.count("help")) throw Exit{stats_help()};
  StatsArgs s;
  auto files = vm.count("file") ? vm["file"].as<std::vector<std::string>>() : std::vector<std::string>{};
  if (files.size() != 1) throw UsageError("metro stats takes one mesh file (see metro stats --help)");
  s.file = files[0];
  if (vm.count("json")) {
    s.json = vm["json"].as<std::string>();
    if (s.json.empty()) throw UsageError("--json needs a path (or - for stdout)");
  }
  if (vm.count("crease-angle")) s.crease_angle = checked(vm["crease-angle"].as<double>(), "-a/--crease-angle", 0, 180, false);
  if (vm.count("grid-max-edge"))
    s.grid_max_edge = checked(vm["grid-max-edge"].as<double>(), "--grid-max-edge", 0, 1e6, false);
  if (vm.count("memory-limit")) {
    s.memory_limit = parse_size(vm["memory-limit"].as<std::string>(), "--memory-limit");
    if (s.memory_limit < kMinMemoryLimit)
      throw UsageError("--memory-limit must be at least " + format_size(kMinMemoryLimit));
  }
  if (vm.count("tmp-dir")) s.tmp_dir = vm["tmp-dir"].as<std::string>();
  s.progress = !vm.count("no-progress");
  if (vm.count("progress")) progress_mode(vm["progress"].as<std::string>(), s.progress, s.progress_lines);
  return s;
}

std::string query_help() {
  return "Usage: metro query RUN.h5 WHAT [options]\n"
         "\n"
         "Answers questions about a finished run (metro A B -o RUN.h5) from the file alone;\n"
         "colorize and above --out also read the pivot mesh named in the file (or --mesh).\n"
         "\n"
         "  summary [--percentiles P,...]     the report again (text, or --json); with other\n"
         "                                    percentiles of |e| than 50,90,95,99,99.9\n"
         "  histogram [--bins N] [--max-error E] [--signed] [--csv P] [--png P]\n"
         "                                    error distribution: N bins over [0, max] (or\n"
         "                                    [-max, max] with --signed) [256]\n"
         "  colorize --out P.ply|P.obj [--mode vertex|texture|signed-texture|upper] [--max-error E]\n"
         "                                    the pivot coloured by the error (upper: by each\n"
         "                                    face's certified bound, a vertex by its largest)\n"
         "  region --box X0 Y0 Z0 X1 Y1 Z1    statistics of the samples inside a box\n"
         "  above E [--possible] [--regions] [--out P.ply]\n"
         "                                    samples with |error| > E, their area and faces;\n"
         "                                    --possible: every face whose certified bound > E;\n"
         "                                    --regions: those faces in connected regions\n"
         "  report --html P.html [--html-faces N] [--max-error E]\n"
         "                                    the run as a self-contained web page (figures,\n"
         "                                    histograms, the pivot in 3-D, worst regions)\n"
         "\n"
         "Common options:\n"
         "  --side forward|backward           which side [forward]; backward needs a -s run\n"
         "  --json PATH                       numbers as JSON (- = stdout)\n"
         "  --partial                         answer for the committed part of an unfinished run\n"
         "  --include beyond,boundary         histogram, region, above: take back the samples that\n"
         "                                    --max-distance / --ignore-boundary counted apart\n"
         "  --mesh PATH                       the pivot, if it moved since the run\n"
         "  --memory-limit SIZE, --tmp-dir DIR, --progress bar|lines|none, --no-progress\n"
         "\n"
         "Examples:\n"
         "  metro query run.h5 summary --json -\n"
         "  metro query run.h5 histogram --bins 64 --csv h.csv --png h.png\n"
         "  metro query run.h5 colorize --mode signed-texture --out err.obj\n"
         "  metro query run.h5 region --box -0.1 0 -0.05 0 0.1 0.05\n"
         "  metro query run.h5 above 0.001 --out bad_faces.ply\n"
         "  metro query run.h5 above 0.001 --regions\n"
         "  metro query run.h5 report --html run.html\n";
}

namespace {

// A finite number given to a query option.
double number(const std::string& t, const std::string& opt) {
  double v;
  if (!parse_double(t, v) || !std::isfinite(v)) throw UsageError("invalid number '" + t + "' for " + opt);
  return v;
}

// A comma-separated list's items ("50,99.5" -> "50", "99.5"; "" -> one empty item).
std::vector<std::string> comma_list(const std::string& list) {
  std::vector<std::string> out;
  for (std::size_t from = 0; from <= list.size();) {
    const std::size_t comma = std::min(list.find(',', from), list.size());
    out.push_back(list.substr(from, comma - from));
    from = comma + 1;
  }
  return out;
}

// The query's verb and positional arguments, and the options that go with it only.
void check_query(QueryArgs& q, const std::vector<std::string>& pos, bool have_box) {
  if (pos.size() < 2) throw UsageError("metro query RUN.h5 WHAT: give the run file and what to ask (see metro query --help)");
  q.run_file = pos[0];
  q.what = pos[1];
  static const char* const verbs[] = {"summary", "histogram", "colorize", "region", "above", "report"};
  bool known = false;
  for (const char* v : verbs) known = known || q.what == v;
  if (!known) throw UsageError("unknown query '" + q.what + "' (summary, histogram, colorize, region, above or report)");
  if (q.what == "above") {
    if (pos.size() != 3) throw UsageError("above needs the error threshold: metro query RUN.h5 above E");
    q.threshold = checked(number(pos[2], "above"), "above E", 0, INFINITY, false);
  } else if (pos.size() > 2) {
    throw UsageError("too many arguments: '" + pos[2] + "'");
  }
  if (q.what == "region") {
    if (!have_box) throw UsageError("region needs --box X0 Y0 Z0 X1 Y1 Z1");
    for (int k = 0; k < 3; ++k) {
      if (q.box[k] > q.box[k + 3])
        throw UsageError("--box: the minimum corner must not exceed the maximum (" + std::string(1, "xyz"[k]) + ": " +
                         std::to_string(q.box[k]) + " > " + std::to_string(q.box[k + 3]) + ")");
    }
  }
  if (q.regions && q.what != "above")
    throw UsageError("--regions goes with above: metro query RUN.h5 above E --regions");
  if (q.include && q.what != "histogram" && q.what != "region" && q.what != "above")
    throw UsageError("--include goes with histogram, region and above (the run's figures leave those samples out)");
  if (q.include && q.possible) throw UsageError("--include has no use with --possible (no run with --max-distance or "
                                                "--ignore-boundary has certified bounds)");
  if (q.what == "colorize" && q.out.empty()) throw UsageError("colorize needs --out P.ply (or P.obj in the texture modes)");
  if (q.what == "report" && q.html.empty()) throw UsageError("report needs --html P.html");
  if (!q.html.empty() && q.what != "report") throw UsageError("--html goes with report: metro query RUN.h5 report --html P.html");
}

}  // namespace

QueryArgs parse_query(const std::vector<std::string>& args) {
  // Hand-parsed: --box takes six numbers that may be negative, which a generic parser
  // would read as options.
  QueryArgs q;
  std::vector<std::string> pos;
  auto need = [&](std::size_t& i, const std::string& opt) -> const std::string& {
    if (i + 1 >= args.size()) throw UsageError(opt + " needs a value");
    return args[++i];
  };
  bool have_box = false;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a == "-h" || a == "--help") throw Exit{query_help()};
    if (a == "--side") {
      q.side = need(i, a);
      if (q.side != "forward" && q.side != "backward")
        throw UsageError("--side must be 'forward' or 'backward' (got '" + q.side + "')");
    } else if (a == "--json") {
      q.json = need(i, a);
    } else if (a == "--partial") {
      q.partial = true;
    } else if (a == "--include") {
      for (const std::string& w : comma_list(need(i, a))) {
        if (w == "beyond") q.include |= kFlagBeyond;
        else if (w == "boundary") q.include |= kFlagOnBoundary;
        else throw UsageError("--include takes beyond, boundary or both (beyond,boundary); got '" + w + "'");
      }
    } else if (a == "--bins") {
      q.bins = static_cast<unsigned>(parse_count(need(i, a), "--bins", 1));
      if (q.bins > 1000000) throw UsageError("--bins must be at most 1000000");
    } else if (a == "--max-error" || a == "-e") {
      q.max_error = checked(number(need(i, a), a), a, 0, INFINITY, true);
    } else if (a == "--percentiles") {
      for (const std::string& p : comma_list(need(i, a))) {
        q.percentiles.push_back(p);
        parse_percentile(p);  // a usage error now, not after reading the file
      }
    } else if (a == "--possible") {
      q.possible = true;
    } else if (a == "--regions") {
      q.regions = true;
    } else if (a == "--signed") {
      q.signed_histogram = true;
    } else if (a == "--png") {
      q.png = need(i, a);
    } else if (a == "--csv") {
      q.csv = need(i, a);
    } else if (a == "--out") {
      q.out = need(i, a);
    } else if (a == "--mode") {
      q.mode = need(i, a);
      if (q.mode != "vertex" && q.mode != "texture" && q.mode != "signed-texture" && q.mode != "upper")
        throw UsageError("--mode must be vertex, texture, signed-texture or upper (got '" + q.mode + "')");
    } else if (a == "--mesh") {
      q.mesh = need(i, a);
    } else if (a == "--html") {
      q.html = need(i, a);
      if (q.html.empty()) throw UsageError("--html needs a path");
    } else if (a == "--html-faces") {
      q.html_faces = parse_count(need(i, a), "--html-faces", 1);
    } else if (a == "--box") {
      for (int k = 0; k < 6; ++k) q.box[k] = number(need(i, a), "--box");
      have_box = true;
    } else if (a == "--memory-limit") {
      q.memory_limit = parse_size(need(i, a), a);
      if (q.memory_limit < kMinMemoryLimit) throw UsageError("--memory-limit must be at least " + format_size(kMinMemoryLimit));
    } else if (a == "--tmp-dir") {
      q.tmp_dir = need(i, a);
    } else if (a == "--no-progress") {
      q.progress = false;
    } else if (a == "--progress") {
      progress_mode(need(i, a), q.progress, q.progress_lines);
    } else if (a.size() > 1 && a[0] == '-' && !(pos.size() == 2 && pos[1] == "above")) {
      throw UsageError("unrecognised option '" + a + "' (see metro query --help)");
    } else {
      pos.push_back(a);
    }
  }
  check_query(q, pos, have_box);
  return q;
}

}  // namespace metro::cli
