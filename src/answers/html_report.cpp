#include "metro/answers/html_report.h"

#include <algorithm>

#include "answers/html_mesh.h"
#include "metro/answers/colorize.h"
#include "metro/answers/query.h"
#include "metro/core/error.h"
#include "metro/core/json.h"
#include "metro/core/paths.h"
#include "metro/core/temp_dir.h"
#include "metro/core/version.h"
#include "metro/run/run_file.h"

namespace metro {

// Embedded at build time (cmake/embed.cmake): three.js r111 and its OrbitControls, the
// page's own script and style.
extern const char* const kThreeJs[];
extern const char* const kReportJs[];
extern const char* const kReportCss[];

namespace {

constexpr unsigned kHistogramBins = 64;

void append_pieces(std::string& out, const char* const* pieces) {
  for (; *pieces; ++pieces) out += *pieces;
}

void append_base64(std::string& out, const void* data, std::size_t n) {
  static const char* const digits = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  const auto* p = static_cast<const unsigned char*>(data);
  out.reserve(out.size() + (n + 2) / 3 * 4);
  std::size_t i = 0;
  for (; i + 3 <= n; i += 3) {
    const std::uint32_t v = std::uint32_t(p[i]) << 16 | std::uint32_t(p[i + 1]) << 8 | p[i + 2];
    for (int k = 3; k >= 0; --k) out += digits[(v >> (6 * k)) & 63];
  }
  if (i < n) {
    const std::uint32_t v = std::uint32_t(p[i]) << 16 | (i + 1 < n ? std::uint32_t(p[i + 1]) << 8 : 0);
    out += digits[(v >> 18) & 63];
    out += digits[(v >> 12) & 63];
    out += i + 1 < n ? digits[(v >> 6) & 63] : '=';
    out += '=';
  }
}

// JSON inside a <script> element: "</" (as in "</script>" in a file name) written "<\/".
std::string script_safe(std::string json) {
  for (std::size_t at = 0; (at = json.find("</", at)) != std::string::npos; at += 3) json.replace(at, 2, "<\\/");
  return json;
}

std::string html_escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '<') out += "&lt;";
    else if (c == '>') out += "&gt;";
    else if (c == '&') out += "&amp;";
    else if (c == '"') out += "&quot;";
    else out += c;
  }
  return out;
}

template <class T>
void data_script(std::string& page, const char* id, const std::vector<T>& v) {
  page += "<script type=\"application/octet-stream\" id=\"";
  page += id;
  page += "\">";
  append_base64(page, v.data(), v.size() * sizeof(T));
  page += "</script>\n";
}

std::string regions_json(const std::vector<ErrorRegion>& regions, double threshold, const AboveResult& above) {
  std::string out;
  JsonWriter j(out, 0);
  j.begin_object();
  j.field("threshold", threshold);
  j.field("faces_above", above.faces);
  j.field("faces_grouped", static_cast<std::uint64_t>(above.face_ids.size()));
  j.key("regions").begin_array();
  for (const ErrorRegion& r : regions) {
    j.raw("{\"faces\": " + std::to_string(r.faces) + ", \"area\": " + format_double(r.area) + ", \"max\": " +
          format_double(r.max) + ", \"first_face\": " + std::to_string(r.first_face) + ", \"centroid\": [" +
          format_double(r.centroid.x) + ", " + format_double(r.centroid.y) + ", " + format_double(r.centroid.z) +
          "], \"lo\": [" + format_double(r.lo.x) + ", " + format_double(r.lo.y) + ", " + format_double(r.lo.z) +
          "], \"hi\": [" + format_double(r.hi.x) + ", " + format_double(r.hi.y) + ", " + format_double(r.hi.z) + "]}");
  }
  j.end_array();
  j.end_object();
  return out;
}

}  // namespace

void write_html_report(const RunFile& run, const std::string& report, const HtmlOptions& o, const Control& ctl) {
  const RunSummary sum = run.summary();
  if (!sum.side_done[0])
    throw MismatchError(run.path() + ": the forward side is not complete: resume the run before its HTML report");
  const std::string mesh = run_pivot_path(sum, Side::forward, o.mesh);
  const double top = o.max_error ? *o.max_error : sum.accumulator[0].stats().max;

  // Each side's histograms, unsigned and signed.
  std::string hist = "{";
  for (Side side : {Side::forward, Side::backward}) {
    if (!sum.side_done[side_index(side)]) continue;
    if (hist.size() > 1) hist += ",";
    hist += std::string("\"") + side_name(side) + "\": {\"unsigned\": " +
            query_histogram(run, side, kHistogramBins, o.max_error, false, ctl).to_json() +
            ", \"signed\": " + query_histogram(run, side, kHistogramBins, o.max_error, true, ctl).to_json() + "}";
  }
  hist += "}";

  // The worst regions of the forward pivot.
  const double threshold = kHtmlRegionFraction * sum.accumulator[0].stats().max;
  const std::size_t memory = static_cast<std::size_t>(o.memory / 2);
  // (query_regions takes about 200 bytes a face: the first faces that a quarter of the
  // budget holds are grouped, and the page says so when that is not all of them.)
  const std::uint64_t max_ids = std::max<std::uint64_t>(1000, o.memory / 4 / 200);
  const AboveResult above = query_above(run, Side::forward, threshold, false, max_ids, memory, o.tmp_dir, ctl);
  std::vector<ErrorRegion> regions = query_regions(run, Side::forward, above.face_ids, mesh, memory, o.tmp_dir, ctl);
  if (regions.size() > kHtmlRegions) regions.resize(kHtmlRegions);

  const detail::HtmlMesh m = detail::html_mesh(run, sum, Side::forward, mesh, o.max_faces, o.memory, o.tmp_dir, ctl);
  std::string info;
  {
    JsonWriter j(info, 0);
    j.begin_object();
    j.field("top", top);
    j.field("vertices", static_cast<std::uint64_t>(m.positions.size() / 3));
    j.field("faces", static_cast<std::uint64_t>(m.index.size() / 3));
    j.field("source_vertices", m.source_vertices);
    j.field("source_faces", m.source_faces);
    j.field("simplified", m.simplified);
    j.field("cell", m.cell);
    j.field("file", base_name(mesh));
    j.end_object();
  }

  ctl.begin("html: writing " + o.out, 0, "");
  std::string page;
  page += "<!doctype html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>metro: ";
  page += html_escape(base_name(sum.a.file)) + " vs " + html_escape(base_name(sum.b.file));
  page += "</title>\n<meta name=\"generator\" content=\"metro " + std::string(version()) + "\">\n<style>\n";
  append_pieces(page, kReportCss);
  page += "</style>\n</head>\n<body>\n";
  page += "<header><h1>metro <span id=\"pair\"></span></h1><div id=\"command\"></div></header>\n";
  page += "<main>\n<section id=\"viewer\"><canvas id=\"canvas\"></canvas>"
          "<div id=\"legend\"></div><div id=\"view-controls\"><label><input type=\"checkbox\" id=\"signed-ramp\"> "
          "signed ramp</label> <button id=\"reset-view\">reset view</button></div><div id=\"mesh-note\"></div></section>\n";
  page += "<aside id=\"regions\"><h2>Worst regions</h2><p id=\"regions-note\"></p><ol id=\"region-list\"></ol></aside>\n";
  page += "</main>\n<section id=\"histograms\"><h2>Histograms</h2><div id=\"histogram-controls\"><label><input "
          "type=\"checkbox\" id=\"hist-log\"> log counts</label> <label><input type=\"checkbox\" id=\"hist-signed\"> "
          "signed</label></div><div id=\"histogram-plots\"></div></section>\n";
  page += "<section id=\"figures\"><h2>Figures</h2><div id=\"side-table\"></div>"
          "<h2>Meshes</h2><div id=\"mesh-table\"></div><div id=\"warnings\"></div></section>\n";
  page += "<footer>metro " + std::string(version()) + " &mdash; three.js r111 (MIT licence) embedded</footer>\n";
  page += "<script type=\"application/json\" id=\"report\">" + script_safe(report) + "</script>\n";
  page += "<script type=\"application/json\" id=\"histogram-data\">" + script_safe(hist) + "</script>\n";
  page += "<script type=\"application/json\" id=\"region-data\">" +
          script_safe(regions_json(regions, threshold, above)) + "</script>\n";
  page += "<script type=\"application/json\" id=\"mesh-info\">" + script_safe(info) + "</script>\n";
  page += "<script type=\"application/json\" id=\"command-line\">" + script_safe("\"" + json_escape(sum.command_line) + "\"") + "</script>\n";
  data_script(page, "mesh-positions", m.positions);
  data_script(page, "mesh-index", m.index);
  data_script(page, "mesh-error", m.error);
  data_script(page, "mesh-signed-error", m.signed_error);
  page += "<script>\n";
  append_pieces(page, kThreeJs);
  page += "</script>\n<script>\n";
  append_pieces(page, kReportJs);
  page += "</script>\n</body>\n</html>\n";

  write_whole_file(o.out, page);
  ctl.end();
}

}  // namespace metro
