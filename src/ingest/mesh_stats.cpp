#include "metro/ingest/mesh_stats.h"
#include "metro/core/paths.h"

#include <cstdio>
#include <map>
#include <sstream>
#include <vector>

#include "metro/core/error.h"
#include "metro/io/input_file.h"
#include "metro/core/json.h"

namespace metro {

std::string MeshStats::to_json(int indent) const {
  std::string out;
  JsonWriter j(out, indent);
  j.begin_object();
  j.field("file", file);
  j.field("format", format);
  j.field("vertices", vertices);
  j.field("faces", faces);
  j.field("area", area);
  j.key("volume");
  if (volume) j.value(*volume);
  else j.null();
  j.field("bbox_diagonal", bbox_diagonal);
  j.key("bbox_min").begin_array().value(bbox.empty() ? 0.0 : bbox.lo.x).value(bbox.empty() ? 0.0 : bbox.lo.y)
      .value(bbox.empty() ? 0.0 : bbox.lo.z).end_array();
  j.key("bbox_max").begin_array().value(bbox.empty() ? 0.0 : bbox.hi.x).value(bbox.empty() ? 0.0 : bbox.hi.y)
      .value(bbox.empty() ? 0.0 : bbox.hi.z).end_array();
  j.field("diameter", diameter);
  j.field("components", components);
  j.field("orientable", orientable);
  j.field("manifold", manifold);
  j.field("edge_manifold", edge_manifold);
  j.field("vertex_manifold", vertex_manifold);
  j.field("closed", closed);
  j.field("edges", edges);
  j.field("boundary_edges", boundary_edges);
  j.field("non_manifold_edges", non_manifold_edges);
  j.field("misoriented_edges", misoriented_edges);
  j.field("non_manifold_vertices", non_manifold_vertices);
  j.field("feature_edge_length", feature_edge_length);
  j.field("crease_angle", crease_angle);
  j.field("unreferenced_vertices", unreferenced_vertices);
  j.field("degenerate_faces", degenerate_faces);
  j.field("duplicate_faces", duplicate_faces);
  j.key("transform");
  if (transform.empty()) {
    j.null();
  } else {
    j.begin_array();
    for (double v : transform) j.value(v);
    j.end_array();
  }
  j.end_object();
  return out;
}

std::string MeshStats::serialize() const {
  std::ostringstream o;
  auto d = [](double v) { return format_double(v); };
  o << "file " << file << "\n"
    << "format " << format << "\n"
    << "vertices " << vertices << "\n"
    << "faces " << faces << "\n"
    << "unreferenced_vertices " << unreferenced_vertices << "\n"
    << "degenerate_faces " << degenerate_faces << "\n"
    << "duplicate_faces " << duplicate_faces << "\n"
    << "area " << d(area) << "\n"
    << "volume " << (volume ? d(*volume) : std::string("none")) << "\n"
    << "bbox " << d(bbox.lo.x) << " " << d(bbox.lo.y) << " " << d(bbox.lo.z) << " " << d(bbox.hi.x) << " "
    << d(bbox.hi.y) << " " << d(bbox.hi.z) << "\n"
    << "bbox_diagonal " << d(bbox_diagonal) << "\n"
    << "diameter " << d(diameter) << "\n"
    << "components " << components << "\n"
    << "orientable " << orientable << "\n"
    << "edge_manifold " << edge_manifold << "\n"
    << "vertex_manifold " << vertex_manifold << "\n"
    << "manifold " << manifold << "\n"
    << "closed " << closed << "\n"
    << "edges " << edges << "\n"
    << "boundary_edges " << boundary_edges << "\n"
    << "non_manifold_edges " << non_manifold_edges << "\n"
    << "misoriented_edges " << misoriented_edges << "\n"
    << "non_manifold_vertices " << non_manifold_vertices << "\n"
    << "feature_edge_length " << d(feature_edge_length) << "\n"
    << "crease_angle " << d(crease_angle) << "\n"
    << "float_coordinates " << float_coordinates << "\n"
    << "max_vertex_faces " << max_vertex_faces << "\n"
    << "busiest_vertex " << busiest_vertex << "\n";
  return o.str();
}

MeshStats MeshStats::deserialize(const std::string& text) {
  std::map<std::string, std::string> kv;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    auto sp = line.find(' ');
    if (sp == std::string::npos) continue;
    kv[line.substr(0, sp)] = line.substr(sp + 1);
  }
  auto get = [&](const char* k) -> const std::string& {
    auto it = kv.find(k);
    if (it == kv.end()) throw IoError(std::string("corrupt mesh statistics cache: no ") + k);
    return it->second;
  };
  auto num = [&](const char* k) {
    double v = 0;
    if (!parse_double(get(k), v)) throw IoError(std::string("corrupt mesh statistics cache: ") + k);
    return v;
  };
  auto u64 = [&](const char* k) {
    std::uint64_t v = 0;
    if (!parse_uint64(get(k), v)) throw IoError(std::string("corrupt mesh statistics cache: ") + k);
    return v;
  };
  auto flag = [&](const char* k) { return get(k) == "1"; };
  MeshStats s;
  s.file = get("file");
  s.format = get("format");
  s.vertices = u64("vertices");
  s.faces = u64("faces");
  s.unreferenced_vertices = u64("unreferenced_vertices");
  s.degenerate_faces = u64("degenerate_faces");
  s.duplicate_faces = u64("duplicate_faces");
  s.area = num("area");
  if (get("volume") != "none") s.volume = num("volume");
  {
    std::istringstream b(get("bbox"));
    std::string t[6];
    for (auto& x : t) b >> x;
    double v[6];
    for (int i = 0; i < 6; ++i) {
      if (!parse_double(t[i], v[i])) throw IoError("corrupt mesh statistics cache: bbox");
    }
    s.bbox.lo = {v[0], v[1], v[2]};
    s.bbox.hi = {v[3], v[4], v[5]};
  }
  s.bbox_diagonal = num("bbox_diagonal");
  s.diameter = num("diameter");
  s.components = u64("components");
  s.orientable = flag("orientable");
  s.edge_manifold = flag("edge_manifold");
  s.vertex_manifold = flag("vertex_manifold");
  s.manifold = flag("manifold");
  s.closed = flag("closed");
  s.edges = u64("edges");
  s.boundary_edges = u64("boundary_edges");
  s.non_manifold_edges = u64("non_manifold_edges");
  s.misoriented_edges = u64("misoriented_edges");
  s.non_manifold_vertices = u64("non_manifold_vertices");
  s.feature_edge_length = num("feature_edge_length");
  s.crease_angle = num("crease_angle");
  s.float_coordinates = flag("float_coordinates");
  // (absent from the caches of metro 0.5.1 and before)
  if (kv.count("max_vertex_faces")) s.max_vertex_faces = u64("max_vertex_faces");
  if (kv.count("busiest_vertex")) s.busiest_vertex = u64("busiest_vertex");
  return s;
}

namespace {
std::string g6(double v) {
  char b[64];
  std::snprintf(b, sizeof b, "%.6g", v);
  return b;
}
}  // namespace

std::string stats_table(const MeshStats* a, const MeshStats* b) {
  struct Row {
    std::string label, va, vb;
  };
  std::vector<Row> rows;
  auto add = [&](const char* label, auto fn) {
    rows.push_back({label, a ? fn(*a) : "", b ? fn(*b) : ""});
  };
  auto yn = [](bool v) { return std::string(v ? "yes" : "no"); };
  add("File", [](const MeshStats& m) { return base_name(m.file); });
  add("Orientable", [&](const MeshStats& m) { return yn(m.orientable); });
  add("2Manifold", [&](const MeshStats& m) { return yn(m.manifold); });
  add("Closed", [&](const MeshStats& m) { return yn(m.closed); });
  add("Vertices", [](const MeshStats& m) { return std::to_string(m.vertices); });
  add("Triangles", [](const MeshStats& m) { return std::to_string(m.faces); });
  add("Conn. Comp.", [](const MeshStats& m) { return std::to_string(m.components); });
  add("BBox Diag", [](const MeshStats& m) { return g6(m.bbox_diagonal); });
  add("Diameter", [](const MeshStats& m) { return g6(m.diameter); });
  add("Edge Length", [](const MeshStats& m) { return g6(m.feature_edge_length); });
  add("Area", [](const MeshStats& m) { return g6(m.area); });
  add("Volume", [](const MeshStats& m) { return m.volume ? g6(*m.volume) : std::string("N/A"); });
  add("Unref. Vert.", [](const MeshStats& m) { return std::to_string(m.unreferenced_vertices); });
  add("Degen. Faces", [](const MeshStats& m) { return std::to_string(m.degenerate_faces); });
  add("Dup. Faces", [](const MeshStats& m) { return std::to_string(m.duplicate_faces); });
  add("Boundary E.", [](const MeshStats& m) { return std::to_string(m.boundary_edges); });
  add("Non-manif. E.", [](const MeshStats& m) { return std::to_string(m.non_manifold_edges); });
  add("Non-manif. V.", [](const MeshStats& m) { return std::to_string(m.non_manifold_vertices); });

  std::size_t w0 = 0, wa = 5, wb = 5;
  for (const auto& r : rows) {
    w0 = std::max(w0, r.label.size());
    wa = std::max(wa, r.va.size());
    wb = std::max(wb, r.vb.size());
  }
  std::string out;
  auto pad = [](const std::string& s, std::size_t w, bool right) {
    std::string p(w > s.size() ? w - s.size() : 0, ' ');
    return right ? p + s : s + p;
  };
  std::string rule = "+" + std::string(w0 + 2, '-') + "+" + std::string(wa + 2, '-') + (b ? "+" + std::string(wb + 2, '-') : "") + "+\n";
  out += rule;
  out += "| " + pad("", w0, false) + " | " + pad("Mesh1", wa, true) + (b ? " | " + pad("Mesh2", wb, true) : "") + " |\n";
  out += rule;
  for (const auto& r : rows) {
    out += "| " + pad(r.label, w0, false) + " | " + pad(r.va, wa, true) + (b ? " | " + pad(r.vb, wb, true) : "") + " |\n";
  }
  out += rule;
  // The paper's legend (its Figure 4) for the one label that reads otherwise.
  const MeshStats& m = a ? *a : *b;
  out += "Edge Length = total length of the FEATURE edges only: dihedral angle over " + g6(m.crease_angle) +
         " degrees (-a), boundary and non-manifold edges\n";
  for (const auto& [name, s] : {std::pair<const char*, const MeshStats*>{"Mesh1", a}, {"Mesh2", b}}) {
    if (!s || s->transform.empty()) continue;
    out += std::string(name) + " read through the matrix (row-major)";
    for (double v : s->transform) out += " " + g6(v);
    out += "\n";
  }
  return out;
}

}  // namespace metro
