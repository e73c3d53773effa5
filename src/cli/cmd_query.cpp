// metro query RUN.h5 WHAT: answers from a run file.

#include <cstdio>
#include <tuple>

#include "cli.h"
#include "commands.h"
#include "metro/answers/colorize.h"
#include "metro/answers/html_report.h"
#include "metro/pipeline/run_compare.h"
#include "metro/core/error.h"
#include "metro/core/temp_dir.h"
#include "metro/io/mesh_reader.h"
#include "metro/core/json.h"
#include "metro/core/memory_budget.h"
#include "metro/answers/query.h"
#include "progress_bar.h"

namespace metro::cli {

namespace {

std::string side_table(const SideStats& s, const std::string& title) {
  char line[200];
  std::string out = title + "\n";
  auto row = [&](const char* k, const std::string& v) {
    std::snprintf(line, sizeof line, "  %-18s %s\n", k, v.c_str());
    out += line;
  };
  row("samples", std::to_string(s.samples) + " (" + std::to_string(s.samples_positive) + " positive, " +
                     std::to_string(s.samples_negative) + " negative)");
  row("area sampled", format_double(s.area_sampled));
  row("max", format_double(s.max) + "  (E+ " + format_double(s.max_positive) + ", E- " + format_double(s.max_negative) + ")");
  row("mean", format_double(s.mean) + "  (E+ " + format_double(s.mean_positive) + ", E- " + format_double(s.mean_negative) + ")");
  row("rms", format_double(s.rms) + "  (E+ " + format_double(s.rms_positive) + ", E- " + format_double(s.rms_negative) + ")");
  row("volume", format_double(s.volume_total) + "  (V+ " + format_double(s.volume_positive) + ", V- " +
                    format_double(s.volume_negative) + ")");
  return out;
}

std::string partial_note(const RunSummary& s, Side side) {
  if (s.complete) return "";
  const std::size_t i = side_index(side);
  return "partial: " + std::to_string(s.chunks_committed[i]) + " of " + std::to_string(s.chunks_planned[i]) +
         " chunks of the " + side_name(side) + " side committed";
}

// What every question needs: the arguments, the progress, the budget and the open run.
struct Query {
  const QueryArgs& q;
  ProgressBar& bar;
  Control control;
  std::uint64_t memory;
  std::unique_ptr<RunFile> run;
  Side side;
  RunSummary sum;
  std::string note;  // "partial: ..." for an unfinished run
};

int ask_summary(Query& x) {
  const QueryArgs& q = x.q;
  CompareResult r = result_of(x.sum);
  if (!q.percentiles.empty()) {
    std::vector<PercentileSpec> ps;
    for (const auto& t : q.percentiles) ps.push_back(parse_percentile(t));
    auto redo = [&](SideResult& s, Side which) {
      s.stats.percentiles = labelled(ps, x.run->percentiles(which, ps, static_cast<std::size_t>(x.memory / 2)));
    };
    redo(r.forward, Side::forward);
    if (r.backward) redo(*r.backward, Side::backward);
  }
  std::string json = report_json(r, false);
  if (!x.note.empty()) json.insert(json.find_last_of('}'), ",\n  \"partial\": \"" + x.note + "\"\n");
  if (!q.json.empty()) write_text_output(q.json, json);
  if (q.json != "-") std::fputs(report_text(r, Verbosity::normal).c_str(), stdout);
  return 0;
}

int ask_histogram(Query& x) {
  const QueryArgs& q = x.q;
  HistogramResult h = query_histogram(*x.run, x.side, q.bins, q.max_error, q.signed_histogram, x.control, q.include);
  x.bar.end();
  if (!q.csv.empty()) write_text_output(q.csv, h.to_csv());
  if (!q.json.empty()) write_text_output(q.json, h.to_json());
  if (!q.png.empty()) {
    const bool forward = x.side == Side::forward;
    const MeshStats& p = forward ? x.sum.a : x.sum.b;
    const MeshStats& other = forward ? x.sum.b : x.sum.a;
    plot_histogram(h, std::string(forward ? "forward: " : "backward: ") + base_name(p.file) + " to " + base_name(other.file) +
                          ", " + std::to_string(h.samples) + " samples",
                   q.png);
  }
  if (q.csv.empty() && q.json.empty() && q.png.empty()) std::fputs(h.to_csv().c_str(), stdout);
  return 0;
}

int ask_colorize(Query& x) {
  const QueryArgs& q = x.q;
  ColorizeOptions c;
  c.side = x.side;
  c.out = q.out;
  c.mode = q.mode == "texture"          ? ColorMode::texture
           : q.mode == "signed-texture" ? ColorMode::signed_texture
           : q.mode == "upper"          ? ColorMode::upper
                                        : ColorMode::vertex;
  c.max_error = q.max_error;
  c.mesh = q.mesh;
  c.memory = x.memory / 2;
  c.tmp_dir = q.tmp_dir;
  c.partial = q.partial;
  const bool ply = q.out.size() > 4 && q.out.compare(q.out.size() - 4, 4, ".ply") == 0;
  const bool obj = q.out.size() > 4 && q.out.compare(q.out.size() - 4, 4, ".obj") == 0;
  if ((c.mode == ColorMode::vertex || c.mode == ColorMode::upper) && !ply)
    throw UsageError("--mode " + q.mode + " writes a PLY: give --out P.ply");
  if (c.mode != ColorMode::vertex && !ply && !obj) throw UsageError("a texture is written as P.obj (+ .mtl, .png) or P.ply");
  colorize(*x.run, c, x.control);
  x.bar.end();
  std::printf("wrote %s\n", q.out.c_str());
  return 0;
}

int ask_region(Query& x) {
  const QueryArgs& q = x.q;
  std::uint64_t read = 0;
  SideAccumulator acc =
      query_region(*x.run, x.side, {q.box[0], q.box[1], q.box[2]}, {q.box[3], q.box[4], q.box[5]}, &read, x.control, q.include);
  x.bar.end();
  const SideStats st = acc.stats();
  const auto chunks = static_cast<std::uint64_t>(x.sum.chunks_committed[side_index(x.side)]);
  std::string json;
  JsonWriter j(json, 2);
  j.begin_object();
  st.write_fields(j);
  j.field("chunks_read", read);
  j.field("chunks", chunks);
  j.end_object();
  json += "\n";
  if (!q.json.empty()) write_text_output(q.json, json);
  if (q.json != "-")
    std::fputs(side_table(st, "region of the " + q.side + " side (" + std::to_string(read) + " of " + std::to_string(chunks) +
                                  " chunks read)")
                   .c_str(),
               stdout);
  return 0;
}

// The regions as a short table: the 20 worst, and how many more.
void print_regions(const std::vector<ErrorRegion>& regions) {
  std::printf("%zu regions (faces sharing an edge), worst first:\n", regions.size());
  std::printf("%6s %9s %12s %12s  %-38s %s\n", "region", "faces", "area", "max", "centroid", "bbox size");
  const std::size_t shown = std::min<std::size_t>(regions.size(), 20);
  for (std::size_t i = 0; i < shown; ++i) {
    const ErrorRegion& r = regions[i];
    const Vec3 d = r.hi - r.lo;
    std::printf("%6zu %9llu %12.6g %12.6g  (%-11.6g %-11.6g %-11.6g) %.3g x %.3g x %.3g\n", i + 1,
                static_cast<unsigned long long>(r.faces), r.area, r.max, r.centroid.x, r.centroid.y, r.centroid.z, d.x,
                d.y, d.z);
  }
  if (regions.size() > shown) std::printf("... and %zu more (all of them with --json)\n", regions.size() - shown);
}

int ask_above(Query& x) {
  const QueryArgs& q = x.q;
  constexpr std::size_t kShown = 20;  // face ids in the text
  const std::uint64_t max_ids = q.json.empty() && !q.regions ? kShown : ~std::uint64_t(0);
  const auto memory = static_cast<std::size_t>(x.memory / 4);
  AboveResult a = query_above(*x.run, x.side, q.threshold, q.possible, max_ids, memory, q.tmp_dir, x.control, q.include);
  const std::string pivot =
      !q.mesh.empty() ? q.mesh : (x.side == Side::forward ? x.sum.identity.mesh_a : x.sum.identity.mesh_b);
  std::vector<ErrorRegion> regions;
  if (q.regions) regions = query_regions(*x.run, x.side, a.face_ids, pivot, memory, q.tmp_dir, x.control);
  x.bar.end();
  if (!q.out.empty())
    write_faces_above(*x.run, x.side, q.threshold, q.possible, pivot, q.out, memory, q.tmp_dir, x.control, q.include);
  if (!q.json.empty()) {
    std::string json;
    JsonWriter j(json, 0);
    j.begin_object();
    j.field("threshold", q.threshold);
    j.field("samples", a.samples);
    j.field("area", a.area);
    j.field("possible", q.possible);
    j.field("faces", a.faces);
    j.key("face_ids").begin_array();
    for (auto f : a.face_ids) j.value(f);
    j.end_array();
    if (q.regions) {
      auto vec = [&](const char* key, const Vec3& v) {
        j.key(key).begin_array();
        for (int k = 0; k < 3; ++k) j.value(v[k]);
        j.end_array();
      };
      j.key("regions").begin_array();
      for (const ErrorRegion& r : regions) {
        j.begin_object();
        j.field("faces", r.faces);
        j.field("area", r.area);
        vec("centroid", r.centroid);
        vec("bbox_min", r.lo);
        vec("bbox_max", r.hi);
        j.field("max", r.max);
        j.field("first_face", r.first_face);
        j.end_object();
      }
      j.end_array();
    }
    j.end_object();
    write_text_output(q.json, json + "\n");
  }
  if (q.json == "-") return 0;
  const auto samples = static_cast<unsigned long long>(a.samples), faces = static_cast<unsigned long long>(a.faces);
  if (q.possible)
    std::printf("%llu samples (area %s) with |error| > %s; %llu faces whose certified bound exceeds it\n", samples,
                format_double(a.area).c_str(), format_double(q.threshold).c_str(), faces);
  else
    std::printf("%llu samples (area %s) with |error| > %s on %llu faces\n", samples, format_double(a.area).c_str(),
                format_double(q.threshold).c_str(), faces);
  if (!a.face_ids.empty()) {
    std::string ids;
    // (All of them beside a JSON file, as that holds.)
    const std::size_t shown = q.json.empty() ? std::min(a.face_ids.size(), kShown) : a.face_ids.size();
    for (std::size_t i = 0; i < shown; ++i) ids += " " + std::to_string(a.face_ids[i]);
    std::printf("faces:%s%s\n", ids.c_str(), a.faces > shown ? " ..." : "");
  }
  if (q.regions) print_regions(regions);
  if (!q.out.empty()) std::printf("wrote %s\n", q.out.c_str());
  return 0;
}

int ask_report(Query& x) {
  const QueryArgs& q = x.q;
  HtmlOptions h;
  h.out = q.html;
  h.max_error = q.max_error;
  h.max_faces = q.html_faces;
  h.mesh = q.mesh;
  h.memory = x.memory;
  h.tmp_dir = q.tmp_dir;
  write_html_report(*x.run, report_json(result_of(x.sum), false), h, x.control);
  x.bar.end();
  std::printf("wrote %s\n", q.html.c_str());
  return 0;
}

}  // namespace

int run_query(const std::vector<std::string>& args, Context& ctx) {
  const QueryArgs q = parse_query(args);
  // Outputs checked before the file is read (exit 3 at once).
  check_output(q.html, "--html");
  check_output(q.json, "--json");
  check_output(q.out, "--out");
  check_output(q.png, "--png");
  check_output(q.csv, "--csv");
  ProgressBar bar(q.progress, q.progress_lines);
  keep_freed_memory(q.memory_limit ? q.memory_limit : default_memory_limit());
  Query x{q, bar, Control{&bar, ctx.cancel}, q.memory_limit ? q.memory_limit : default_memory_limit(),
          RunFile::open_read(q.run_file), q.side == "backward" ? Side::backward : Side::forward, {}, {}};
  x.sum = query_summary(*x.run, x.side, q.partial);
  // The meshes read again (colours, textures, regions) the way the run read them: its
  // range images' rule, its matrices (the pivot's also where --mesh finds it now).
  {
    const RunIdentity& id = x.sum.identity;
    ReadOptions ro;
    ro.grid_max_edge = id.grid_max_edge;
    using Placed = std::tuple<std::string, std::string, Side>;
    for (const auto& [path, text, side] :
         {Placed{id.mesh_a, id.transform_a, Side::forward}, Placed{id.mesh_b, id.transform_b, Side::backward}}) {
      if (text.empty()) continue;
      const Transform t = Transform::parse(text, q.run_file + ": its transform");
      ro.transforms.push_back({path, t});
      if (!q.mesh.empty() && side == x.side) ro.transforms.push_back({absolute_path(q.mesh), t});
    }
    set_read_options(ro);
  }
  x.note = partial_note(x.sum, x.side);
  if (!x.note.empty()) std::fprintf(stderr, "metro: %s\n", x.note.c_str());
  if (q.what == "summary") return ask_summary(x);
  if (q.what == "histogram") return ask_histogram(x);
  if (q.what == "colorize") return ask_colorize(x);
  if (q.what == "region") return ask_region(x);
  if (q.what == "report") return ask_report(x);
  return ask_above(x);
}

}  // namespace metro::cli
