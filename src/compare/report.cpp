// The report of a comparison: SPEC.md's JSON and the text of the paper's Figure 4.

#include <cstdio>

#include "metro/compare/compare.h"
#include "metro/core/paths.h"
#include "metro/core/json.h"
#include "metro/core/version.h"

namespace metro {

namespace {

std::string side_object(const SideResult& s) {
  // SPEC.md's SIDE keys, then how the side was sampled.
  std::string out;
  JsonWriter j(out, 0);
  j.begin_object();
  s.stats.write_fields(j);
  j.field("step", s.step);
  j.field("lattice_spacing", s.h);
  if (s.stats.beyond_counted) j.field("max_distance", s.max_distance);
  if (s.bounds) {
    j.key("bound").begin_object();
    j.field("tolerance", s.bound_tolerance);
    j.field("points_evaluated", s.bounds->points);
    j.field("faces_subdivided", s.bounds->refined);
    j.field("faces_at_limit", s.bounds->unfinished);
    j.end_object();
  }
  j.end_object();
  return out;
}

std::string g(double v, const char* fmt = "%.6g") {
  char b[64];
  std::snprintf(b, sizeof b, fmt, v);
  return b;
}

std::string pct(double v, double diag) { return diag > 0 ? "(" + g(100.0 * v / diag, "%.4f") + "%)" : "(-)"; }


void side_text(std::string& out, const char* title, const SideResult& s, const MeshStats& pivot, const MeshStats& other,
               Verbosity v, const MeshStats& a, const MeshStats& b) {
  const double da = a.bbox_diagonal, db = b.bbox_diagonal;
  auto row = [&](const char* label, double value) {
    char line[160];
    std::snprintf(line, sizeof line, "| %-4s %-13s %-12s %-12s |\n", label, g(value).c_str(), pct(value, da).c_str(),
                  pct(value, db).c_str());
    out += line;
  };
  const SideStats& st = s.stats;
  if (v == Verbosity::quiet) {
    char line[320];
    std::snprintf(line, sizeof line, "%s: samples %llu  max %s  mean %s  rms %s  E+ %s  E- %s", title,
                  static_cast<unsigned long long>(st.samples), g(st.max).c_str(), g(st.mean).c_str(),
                  g(st.rms).c_str(), g(st.max_positive).c_str(), g(st.max_negative).c_str());
    out += line;
    if (st.upper) out += "  upper " + g(*st.upper);
    if (st.beyond_counted) out += "  beyond " + std::to_string(st.samples_beyond);
    if (st.boundary_counted) out += "  on boundary " + std::to_string(st.samples_on_boundary);
    out += "\n";
    return;
  }
  out += std::string(title) + ": " + base_name(pivot.file) + " sampled, distances to " + base_name(other.file) + "\n";
  const std::string rule = "+----------------------------------------------+\n";
  auto heading = [&](const char* h) {
    std::string t = std::string("+--- ") + h + " ";
    t += std::string(rule.size() - 2 - t.size(), '-') + "+\n";
    out += t;
  };
  out += rule;
  char line[160];
  std::snprintf(line, sizeof line, "| %-18s %25llu |\n", "Samples", static_cast<unsigned long long>(st.samples));
  out += line;
  std::snprintf(line, sizeof line, "| %-18s %25llu |\n", "Vertices evaluated",
                static_cast<unsigned long long>(st.vertices_evaluated));
  out += line;
  std::snprintf(line, sizeof line, "| %-18s %25s |\n", "Area sampled", g(st.area_sampled).c_str());
  out += line;
  // Counted apart (--max-distance, --ignore-boundary): in no figure below.
  auto apart = [&](const char* label, std::uint64_t n, double area) {
    std::snprintf(line, sizeof line, "| %-18s %25s |\n", label,
                  (std::to_string(n) + " (area " + g(area, "%.4g") + ")").c_str());
    out += line;
  };
  if (st.beyond_counted) apart("Beyond max dist.", st.samples_beyond, st.area_beyond);
  if (st.boundary_counted) apart("On other's border", st.samples_on_boundary, st.area_on_boundary);
  std::snprintf(line, sizeof line, "| %-18s %25s |\n", "Step (% of diag)", (g(s.step, "%.4g") + "% = " + g(s.h)).c_str());
  out += line;
  std::snprintf(line, sizeof line, "| %-18s %12s %12s |\n", "", "% of Mesh1", "% of Mesh2");
  out += line;
  heading("Maximal Error");
  row("E+ :", st.max_positive);
  row("E- :", st.max_negative);
  row("Et :", st.max);
  if (st.upper) row("Et<=", *st.upper);  // certified
  heading("Mean Error");
  row("E+ :", st.mean_positive);
  row("E- :", st.mean_negative);
  row("Et :", st.mean);
  heading("Mean Square Error (RMS)");
  row("E+ :", st.rms_positive);
  row("E- :", st.rms_negative);
  row("Et :", st.rms);
  if (!st.percentiles.empty()) {
    heading("Percentiles of |e|, by area");
    for (const auto& [label, value] : st.percentiles) {
      std::snprintf(line, sizeof line, "| %-5s %-12s %-12s %-12s |\n", (label + "%").c_str(), g(value).c_str(),
                    pct(value, da).c_str(), pct(value, db).c_str());
      out += line;
    }
  }
  heading("Volume of Difference");
  std::snprintf(line, sizeof line, "| %-4s %-39s |\n", "V+ :", g(st.volume_positive).c_str());
  out += line;
  std::snprintf(line, sizeof line, "| %-4s %-39s |\n", "V- :", g(st.volume_negative).c_str());
  out += line;
  std::snprintf(line, sizeof line, "| %-4s %-39s |\n", "Vt :", g(st.volume_total).c_str());
  out += line;
  if (v == Verbosity::verbose) {
    heading("Work");
    double sps = s.seconds > 0 ? static_cast<double>(st.samples) / s.seconds : 0;
    double fps = st.samples ? static_cast<double>(s.faces_tested) / static_cast<double>(st.samples) : 0;
    std::snprintf(line, sizeof line, "| %-18s %25s |\n", "Time (s)", g(s.seconds, "%.3f").c_str());
    out += line;
    std::snprintf(line, sizeof line, "| %-18s %25s |\n", "Samples / s", g(sps, "%.4g").c_str());
    out += line;
    std::snprintf(line, sizeof line, "| %-19s %24s |\n", "Faces tested/sample", g(fps, "%.3f").c_str());
    out += line;
    std::snprintf(line, sizeof line, "| %-18s %25s |\n", "Index build (s)", g(s.index_seconds, "%.3f").c_str());
    out += line;
    std::snprintf(line, sizeof line, "| %-18s %25s |\n", "Cell size", g(s.cell_size).c_str());
    out += line;
    std::snprintf(line, sizeof line, "| %-18s %25llu |\n", "Index bricks", static_cast<unsigned long long>(s.bricks));
    out += line;
    if (s.bricks > 1) {
      std::snprintf(line, sizeof line, "| %-18s %25llu |\n", "Brick loads", static_cast<unsigned long long>(s.brick_loads));
      out += line;
    }
    if (s.verify) {
      std::snprintf(line, sizeof line, "| %-18s %25s |\n", "Embree check",
                    (std::to_string(s.verify->samples) + " max diff " + g(s.verify->max_abs_diff, "%.3g")).c_str());
      out += line;
    }
  }
  out += rule;
}

// --feature-edges' figures of a side (feature_side.h), with the distance that matched them
// (its --max-distance, in model units: each side's own with D%).
std::string feature_object(const SideResult& s) {
  const FeatureStats& f = *s.features;
  std::string out;
  JsonWriter j(out, 0);
  auto opt = [&](const char* k, const std::optional<double>& v) {
    j.key(k);
    if (v) j.value(*v);
    else j.null();
  };
  j.begin_object();
  j.field("edges", f.edges);
  j.field("other_edges", f.other_edges);
  j.field("length", f.length);
  j.field("samples", f.samples);
  j.field("samples_matched", f.samples_matched);
  j.field("matched_length", f.matched_length);
  j.field("unmatched_length", f.unmatched_length);
  opt("max_distance", s.stats.beyond_counted ? std::optional<double>(s.max_distance) : std::nullopt);
  opt("max", f.max);
  opt("mean", f.mean);
  opt("rms", f.rms);
  opt("mean_angle", f.mean_angle);
  j.end_object();
  return out;
}

void feature_json(JsonWriter& j, const CompareResult& r) {
  j.key("feature_edges");
  if (!r.forward.features) {
    j.null();
    return;
  }
  j.begin_object();
  j.field("crease_angle", r.a.crease_angle);
  j.key("forward").raw(feature_object(r.forward));
  j.key("backward");
  if (r.backward && r.backward->features) j.raw(feature_object(*r.backward));
  else j.null();
  j.end_object();
}

void feature_text(std::string& out, const char* title, const FeatureStats& f, const MeshStats& pivot, Verbosity v) {
  const auto figure = [&](const char* label, const std::optional<double>& x, bool length) {
    if (!x) return std::string(label) + " -";
    return std::string(label) + " " + g(*x) + (length ? " " + pct(*x, pivot.bbox_diagonal) : std::string(" deg"));
  };
  const std::string figures = figure("max", f.max, true) + "  " + figure("mean", f.mean, true) + "  " +
                              figure("rms", f.rms, true) + "  " + figure("angle", f.mean_angle, false);
  if (v == Verbosity::quiet) {
    out += std::string(title) + " feature edges: " + figures + "\n";
    return;
  }
  out += "  " + std::string(title) + ": " + std::to_string(f.edges) + " edges, length " + g(f.length) + ", " +
         std::to_string(f.samples) + " samples; the other mesh has " + std::to_string(f.other_edges) + "\n";
  out += "    " + figures + "\n";
  if (f.unmatched_length > 0 || f.samples_matched < f.samples)
    out += "    matched length " + g(f.matched_length) + ", unmatched " + g(f.unmatched_length) +
           (f.other_edges == 0 ? " (the other mesh has no feature edges)" : " (beyond --max-distance)") + "\n";
}

}  // namespace

std::string report_json(const CompareResult& r, bool with_timing) {
  std::string out;
  JsonWriter j(out, 2);
  j.begin_object();
  j.field("version", version());
  j.key("meshes").begin_array().raw(r.a.to_json(0)).raw(r.b.to_json(0)).end_array();
  j.key("forward").raw(side_object(r.forward));
  j.key("backward");
  if (r.backward) j.raw(side_object(*r.backward));
  else j.null();
  j.key("hausdorff");
  if (r.hausdorff) j.value(*r.hausdorff);
  else j.null();
  j.key("hausdorff_upper");
  if (r.hausdorff_upper) j.value(*r.hausdorff_upper);
  else j.null();
  j.key("verify");
  if (auto v = r.verify()) {
    j.begin_object().field("samples", v->samples).field("max_abs_diff", v->max_abs_diff).end_object();
  } else {
    j.null();
  }
  feature_json(j, r);
  j.key("warnings").begin_array();
  for (const auto& w : r.warnings) j.value(w);
  j.end_array();
  if (!with_timing) {
    j.end_object();
    out += "\n";
    return out;
  }
  // Everything that may change from run to run lives here.
  j.key("timing").begin_object();
  j.field("seconds", r.seconds);
  j.field("samples_per_second", r.seconds > 0 ? static_cast<double>(r.samples()) / r.seconds : 0.0);
  j.field("read_seconds", r.read_seconds);
  j.key("ingest").begin_object();
  for (const auto& [name, t] : {std::pair<const char*, const IngestTiming&>{"a", r.ingest_a}, {"b", r.ingest_b}}) {
    j.key(name).begin_object();
    j.field("decode", t.decode);
    j.field("dereference", t.dereference);
    j.field("faces", t.faces);
    j.field("edges", t.edges);
    j.field("components", t.components);
    j.field("store", t.store);
    j.field("corners_in_window", t.corners_in_window);
    j.field("stars_in_window", t.stars_in_window);
    j.field("vertex_ranges", t.vertex_ranges);
    j.end_object();
  }
  j.end_object();
  j.field("scratch_peak_bytes", r.scratch_peak_bytes);
  j.field("scratch_estimate_bytes", r.scratch_estimate_bytes);
  j.field("threads", static_cast<std::uint64_t>(r.threads));
  j.field("memory_limit", r.memory_limit);
  auto side_timing = [&](const char* name, const SideResult& s) {
    j.key(name).begin_object();
    j.field("seconds", s.seconds);
    j.field("index_seconds", s.index_seconds);
    j.field("samples_per_second", s.seconds > 0 ? static_cast<double>(s.stats.samples) / s.seconds : 0.0);
    j.field("faces_tested_per_sample",
            s.stats.samples ? static_cast<double>(s.faces_tested) / static_cast<double>(s.stats.samples) : 0.0);
    j.field("cell_size", s.cell_size);
    j.field("chunks", s.chunks);
    j.field("bricks", s.bricks);
    j.field("brick_loads", s.brick_loads);
    j.field("vertices_seconds", s.vertices_seconds);
    j.field("vertex_path", s.vertex_path);
    j.field("vertex_window", s.vertex_window);
    j.field("vertex_spilled", s.vertex_spilled);
    if (s.features) j.field("feature_seconds", s.feature_seconds);
    if (s.join_seconds >= 0) j.field("join_seconds", s.join_seconds);
    j.end_object();
  };
  side_timing("forward", r.forward);
  if (r.backward) side_timing("backward", *r.backward);
  // Every process's own figures (one alone): what mpirun's scaling is made of.
  j.key("ranks").begin_array();
  for (const RankFigures& f : r.ranks) {
    j.begin_object();
    j.field("seconds", f.seconds);
    j.field("read_seconds", f.read_seconds);
    j.field("forward_seconds", f.forward_seconds);
    j.field("backward_seconds", f.backward_seconds);
    j.field("chunks", f.chunks);
    j.field("bytes_sent", f.bytes_sent);
    j.field("bytes_received", f.bytes_received);
    j.key("bytes_by_stage").begin_object();
    const char* const stages[3] = {"sums", "vertices", "percentiles"};
    for (int k = 0; k < 3; ++k) {
      j.key(stages[k]).begin_object();
      j.field("sent", f.sent_by_stage[k]);
      j.field("received", f.received_by_stage[k]);
      j.end_object();
    }
    j.end_object();
    j.end_object();
  }
  j.end_array();
  j.end_object();
  j.end_object();
  out += "\n";
  return out;
}

std::string report_text(const CompareResult& r, Verbosity v) {
  std::string out;
  if (v != Verbosity::quiet) {
    out += std::string("metro ") + version() + "\n";
    out += stats_table(&r.a, &r.b);
    out += "\n";
  }
  side_text(out, "Forward", r.forward, r.a, r.b, v, r.a, r.b);
  if (r.backward) {
    if (v != Verbosity::quiet) out += "\n";
    side_text(out, "Backward", *r.backward, r.b, r.a, v, r.a, r.b);
  }
  if (r.hausdorff) {
    out += (v == Verbosity::quiet ? "" : "\n") + std::string("Hausdorff distance: ") + g(*r.hausdorff) + " " +
           pct(*r.hausdorff, r.a.bbox_diagonal) + " " + pct(*r.hausdorff, r.b.bbox_diagonal) + "\n";
    if (r.hausdorff_upper)
      out += "  certified at most:  " + g(*r.hausdorff_upper) + " " + pct(*r.hausdorff_upper, r.a.bbox_diagonal) + " " +
             pct(*r.hausdorff_upper, r.b.bbox_diagonal) + "\n";
  }
  if (r.forward.features) {
    if (v != Verbosity::quiet)
      out += "\nFeature edges (dihedral angle over " + g(r.a.crease_angle) + " deg, and borders), distances to the "
             "other mesh's:\n";
    feature_text(out, "Forward", *r.forward.features, r.a, v);
    if (r.backward && r.backward->features) feature_text(out, "Backward", *r.backward->features, r.b, v);
  }
  if (v == Verbosity::verbose) {
    char line[200];
    std::snprintf(line, sizeof line, "\nTotal %.3f s (reading %.3f s), %llu samples, %s samples/s, %u threads\n", r.seconds,
                  r.read_seconds, static_cast<unsigned long long>(r.samples()),
                  g(r.seconds > 0 ? static_cast<double>(r.samples()) / r.seconds : 0, "%.4g").c_str(), r.threads);
    out += line;
  }
  return out;
}

}  // namespace metro
