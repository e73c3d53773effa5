#pragma once
// Test helpers: tiny meshes built in code whose answers are known exactly, writers of
// one mesh in many encodings, a scratch directory, and a way to run the metro binary.

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <random>
#include <algorithm>
#include <array>
#include <sstream>
#include <string>
#include <vector>

#include "metro/core/temp_dir.h"
#include "metro/core/vec.h"

#ifndef METRO_EXE
#define METRO_EXE "metro"
#endif
#ifndef METRO_SOURCE_DIR
#define METRO_SOURCE_DIR "."
#endif

namespace metro::test {

// A polygon mesh (faces may have more than 3 corners).
struct PolyMesh {
  std::vector<Vec3> vertices;
  std::vector<std::vector<std::uint32_t>> faces;

  std::size_t triangles() const {
    std::size_t n = 0;
    for (const auto& f : faces) n += f.size() - 2;
    return n;
  }
  // Area of the fan triangulation.
  double area() const {
    double a = 0;
    for (const auto& f : faces)
      for (std::size_t k = 1; k + 1 < f.size(); ++k)
        a += 0.5 * norm(cross(vertices[f[k]] - vertices[f[0]], vertices[f[k + 1]] - vertices[f[0]]));
    return a;
  }
};

inline std::string datasets() { return std::string(METRO_SOURCE_DIR) + "/../shared/datasets"; }
inline std::string fixture(const std::string& name) { return std::string(METRO_SOURCE_DIR) + "/tests/fixtures/" + name; }
inline bool have_datasets() { return file_exists(datasets() + "/README.md"); }

// The unit cube [0,1]^3 scaled by s about `center`, outward-facing triangles.
inline PolyMesh cube(double s = 1.0, Vec3 center = {0.5, 0.5, 0.5}) {
  PolyMesh m;
  for (int i = 0; i < 8; ++i) {
    Vec3 p{double(i & 1), double((i >> 1) & 1), double((i >> 2) & 1)};
    m.vertices.push_back(center + (p - Vec3{0.5, 0.5, 0.5}) * s);
  }
  const std::uint32_t q[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (auto& f : q) {
    m.faces.push_back({f[0], f[1], f[2]});
    m.faces.push_back({f[0], f[2], f[3]});
  }
  return m;
}

// A (nx x ny)-quad grid over [0,1]^2 at height z, as quads; `bump` adds a smooth height
// field whose values are float-exact.
inline PolyMesh grid(int nx, int ny, double z = 0, bool bump = false) {
  PolyMesh m;
  for (int j = 0; j <= ny; ++j)
    for (int i = 0; i <= nx; ++i) {
      double x = double(i) / nx, y = double(j) / ny;
      double h = z + (bump ? 0.1 * std::sin(3 * x) * std::cos(2 * y) : 0.0);
      m.vertices.push_back({double(float(x)), double(float(y)), double(float(h))});
    }
  auto id = [&](int i, int j) { return static_cast<std::uint32_t>(j * (nx + 1) + i); };
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) m.faces.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)});
  return m;
}

// Fan-triangulated copy.
inline PolyMesh triangulated(const PolyMesh& p) {
  PolyMesh m;
  m.vertices = p.vertices;
  for (const auto& f : p.faces)
    for (std::size_t k = 1; k + 1 < f.size(); ++k) m.faces.push_back({f[0], f[k], f[k + 1]});
  return m;
}

// The faces in an order of no locality (a seeded shuffle), as the worst file would have
// them: the ingest's stars then go to its sort, and a store's order owes nothing to the
// file's.
inline PolyMesh faces_shuffled(PolyMesh m, unsigned seed) {
  std::mt19937 rng(seed);
  std::shuffle(m.faces.begin(), m.faces.end(), rng);
  return m;
}

inline void write_file(const std::string& path, const std::string& data) {
  std::ofstream o(path, std::ios::binary);
  o << data;
}

inline std::string read_file(const std::string& path) {
  std::ifstream i(path, std::ios::binary);
  std::stringstream s;
  s << i.rdbuf();
  return s.str();
}

inline std::string num(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

// ---- encodings ----
inline std::string ply_ascii(const PolyMesh& m, const char* eol = "\n") {
  std::string s = std::string("ply") + eol + "format ascii 1.0" + eol + "comment test mesh" + eol +
                  "element vertex " + std::to_string(m.vertices.size()) + eol + "property double x" + eol +
                  "property double y" + eol + "property double z" + eol + "element face " +
                  std::to_string(m.faces.size()) + eol + "property list uchar int vertex_indices" + eol + "end_header" + eol;
  for (const auto& v : m.vertices) s += num(v.x) + " " + num(v.y) + " " + num(v.z) + eol;
  for (const auto& f : m.faces) {
    s += std::to_string(f.size());
    for (auto i : f) s += " " + std::to_string(i);
    s += eol;
  }
  return s;
}

template <class T>
inline void put(std::string& s, T v, bool big) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  if (big)
    for (std::size_t i = 0; i < sizeof(T) / 2; ++i) std::swap(b[i], b[sizeof(T) - 1 - i]);
  s.append(b, sizeof(T));
}

// Big-endian, double coordinates, uint indices with a ushort count.
inline std::string ply_big_endian_double(const PolyMesh& m) {
  std::string s = "ply\nformat binary_big_endian 1.0\nelement vertex " + std::to_string(m.vertices.size()) +
                  "\nproperty double x\nproperty double y\nproperty double z\nelement face " +
                  std::to_string(m.faces.size()) + "\nproperty list ushort uint vertex_indices\nend_header\n";
  for (const auto& v : m.vertices) {
    put(s, v.x, true);
    put(s, v.y, true);
    put(s, v.z, true);
  }
  for (const auto& f : m.faces) {
    put(s, static_cast<std::uint16_t>(f.size()), true);
    for (auto i : f) put(s, static_cast<std::uint32_t>(i), true);
  }
  return s;
}

// Little-endian float, a camera element first, properties ordered z y x with extras, and
// a face element with an extra property before and after the list.
inline std::string ply_little_endian_camera_zyx(const PolyMesh& m) {
  std::string s =
      "ply\nformat binary_little_endian 1.0\nobj_info made for metro's tests\nelement camera 1\n"
      "property float view_px\nproperty float view_py\nproperty float view_pz\n"
      "element vertex " + std::to_string(m.vertices.size()) +
      "\nproperty float z\nproperty uchar flags\nproperty float y\nproperty float x\nproperty float confidence\n"
      "element face " + std::to_string(m.faces.size()) +
      "\nproperty short tag\nproperty list uchar int vertex_index\nproperty float quality\nend_header\n";
  put(s, 1.0f, false);
  put(s, 2.0f, false);
  put(s, 3.0f, false);
  for (const auto& v : m.vertices) {
    put(s, float(v.z), false);
    put(s, std::uint8_t(7), false);
    put(s, float(v.y), false);
    put(s, float(v.x), false);
    put(s, 0.5f, false);
  }
  for (const auto& f : m.faces) {
    put(s, std::int16_t(-3), false);
    put(s, static_cast<std::uint8_t>(f.size()), false);
    for (auto i : f) put(s, static_cast<std::int32_t>(i), false);
    put(s, 0.25f, false);
  }
  return s;
}

inline std::string off(const PolyMesh& m) {
  std::string s = "OFF\n# metro test\n" + std::to_string(m.vertices.size()) + " " + std::to_string(m.faces.size()) + " 0\n";
  for (const auto& v : m.vertices) s += num(v.x) + " " + num(v.y) + " " + num(v.z) + "\n";
  for (const auto& f : m.faces) {
    s += std::to_string(f.size());
    for (auto i : f) s += " " + std::to_string(i);
    s += "\n";
  }
  return s;
}

// OBJ with v/vt/vn corners and negative (relative) indices on every other face.
inline std::string obj(const PolyMesh& m) {
  std::string s = "# metro test\nmtllib none.mtl\no mesh\n";
  for (const auto& v : m.vertices) s += "v " + num(v.x) + " " + num(v.y) + " " + num(v.z) + "\n";
  s += "vt 0 0\nvn 0 0 1\ns off\n";
  long nv = static_cast<long>(m.vertices.size());
  for (std::size_t k = 0; k < m.faces.size(); ++k) {
    s += "f";
    for (auto i : m.faces[k]) {
      if (k % 2) s += " " + std::to_string(static_cast<long>(i) - nv) + "//1";
      else s += " " + std::to_string(i + 1) + "/1/1";
    }
    s += "\n";
  }
  return s;
}

inline std::string stl_ascii(const PolyMesh& m) {
  std::string s = "solid test\n";
  for (const auto& f : m.faces)
    for (std::size_t k = 1; k + 1 < f.size(); ++k) {
      s += " facet normal 0 0 0\n  outer loop\n";
      for (auto i : {f[0], f[k], f[k + 1]}) {
        const Vec3& v = m.vertices[i];
        s += "   vertex " + num(v.x) + " " + num(v.y) + " " + num(v.z) + "\n";
      }
      s += "  endloop\n endfacet\n";
    }
  return s + "endsolid test\n";
}

inline std::string stl_binary(const PolyMesh& m) {
  std::string s(80, ' ');
  s.replace(0, 11, "solid fake ");  // many binary files begin like an ascii one
  put(s, static_cast<std::uint32_t>(m.triangles()), false);
  for (const auto& f : m.faces)
    for (std::size_t k = 1; k + 1 < f.size(); ++k) {
      for (int a = 0; a < 3; ++a) put(s, 0.0f, false);
      for (auto i : {f[0], f[k], f[k + 1]}) {
        const Vec3& v = m.vertices[i];
        put(s, float(v.x), false);
        put(s, float(v.y), false);
        put(s, float(v.z), false);
      }
      put(s, std::uint16_t(0), false);
    }
  return s;
}

inline std::string inventor(const PolyMesh& m) {
  std::string s = "#Inventor V2.0 ascii\n\nSeparator {\n  ShapeHints { vertexOrdering COUNTERCLOCKWISE }\n"
                  "  DEF pts Coordinate3 {\n    point [\n";
  for (std::size_t i = 0; i < m.vertices.size(); ++i) {
    const Vec3& v = m.vertices[i];
    s += "      " + num(v.x) + " " + num(v.y) + " " + num(v.z) + (i + 1 < m.vertices.size() ? ",\n" : "\n");
  }
  s += "    ]\n  }\n  IndexedFaceSet {\n    coordIndex [\n";
  for (const auto& f : m.faces) {
    s += "     ";
    for (auto i : f) s += " " + std::to_string(i) + ",";
    s += " -1,\n";
  }
  return s + "    ]\n  }\n}\n";
}

inline std::string raw_text(const PolyMesh& t) {
  std::string s = "# raw indexed mesh\n" + std::to_string(t.vertices.size()) + " " + std::to_string(t.triangles()) + "\n";
  for (const auto& v : t.vertices) s += num(v.x) + " " + num(v.y) + " " + num(v.z) + "\n";
  for (const auto& f : t.faces)
    for (std::size_t k = 1; k + 1 < f.size(); ++k)
      s += std::to_string(f[0]) + " " + std::to_string(f[k]) + " " + std::to_string(f[k + 1]) + "\n";
  return s;
}

inline std::string raw_binary(const PolyMesh& t, bool doubles) {
  std::string s = "METRORAW";
  put(s, std::uint32_t(1), false);
  put(s, std::uint32_t(doubles ? 1 : 0), false);
  put(s, static_cast<std::uint64_t>(t.vertices.size()), false);
  put(s, static_cast<std::uint64_t>(t.triangles()), false);
  for (const auto& v : t.vertices) {
    if (doubles) {
      put(s, v.x, false);
      put(s, v.y, false);
      put(s, v.z, false);
    } else {
      put(s, float(v.x), false);
      put(s, float(v.y), false);
      put(s, float(v.z), false);
    }
  }
  for (const auto& f : t.faces)
    for (std::size_t k = 1; k + 1 < f.size(); ++k) {
      put(s, f[0], false);
      put(s, f[k], false);
      put(s, f[k + 1], false);
    }
  return s;
}

// A scratch directory removed after the test.
class Scratch {
public:
  Scratch() : dir_("", "metro-test") {}
  std::string path(const std::string& name) const { return dir_.file(name); }
  std::string write(const std::string& name, const std::string& data) const {
    write_file(path(name), data);
    return path(name);
  }
  TempDir& dir() { return dir_; }

private:
  TempDir dir_;
};

// Runs the metro binary with `args` (a shell-quoted string); returns the exit code and
// what it printed.
struct RunResult {
  int code = -1;
  std::string out, err;
};

inline RunResult run_metro(const std::string& args, const std::string& env = "") {
  TempDir d("", "metro-run");
  std::string cmd = env + (env.empty() ? "" : " ") + METRO_EXE + " " + args + " >" + d.file("out") + " 2>" + d.file("err");
  int status = std::system(cmd.c_str());
  RunResult r;
  if (WIFEXITED(status)) r.code = WEXITSTATUS(status);
  r.out = read_file(d.file("out"));
  r.err = read_file(d.file("err"));
  return r;
}

// Runs the shell command `cmd`; returns its exit code and what it printed.
inline RunResult run_command(const std::string& cmd) {
  TempDir d("", "metro-cmd");
  const int status = std::system((cmd + " >" + d.file("o") + " 2>" + d.file("e")).c_str());
  RunResult r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = read_file(d.file("o"));
  r.err = read_file(d.file("e"));
  return r;
}

// Runs `code` with the Python of the end-to-end checks (h5py, numpy, Open3D); returns its
// exit code and what it printed.
inline RunResult run_python(const std::string& code) {
  TempDir d("", "metro-py");
  write_file(d.file("check.py"), code);
  return run_command(std::string(METRO_PYTHON) + " " + d.file("check.py"));
}

}  // namespace metro::test

namespace metro::test {

// An icosphere of radius r: 20 * 4^levels outward-facing triangles, vertices on the sphere.
inline PolyMesh icosphere(int levels, double r = 1.0) {
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  PolyMesh m;
  Vec3 base[12] = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
                   {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  for (auto& v : base) m.vertices.push_back(v / norm(v));
  std::vector<std::array<std::uint32_t, 3>> f = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                                                 {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                                                 {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                                                 {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  for (int l = 0; l < levels; ++l) {
    std::map<std::pair<std::uint32_t, std::uint32_t>, std::uint32_t> mid;
    auto midpoint = [&](std::uint32_t a, std::uint32_t b) {
      auto key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      Vec3 p = m.vertices[a] + m.vertices[b];
      m.vertices.push_back(p / norm(p));
      return mid[key] = static_cast<std::uint32_t>(m.vertices.size() - 1);
    };
    std::vector<std::array<std::uint32_t, 3>> g;
    for (auto& tri : f) {
      std::uint32_t a = midpoint(tri[0], tri[1]), b = midpoint(tri[1], tri[2]), c = midpoint(tri[2], tri[0]);
      g.push_back({tri[0], a, c});
      g.push_back({tri[1], b, a});
      g.push_back({tri[2], c, b});
      g.push_back({a, b, c});
    }
    f = g;
  }
  for (auto& v : m.vertices) v = v * r;
  for (auto& tri : f) m.faces.push_back({tri[0], tri[1], tri[2]});
  return m;
}

}  // namespace metro::test

namespace metro::test {

// Binary little-endian PLY with float coordinates (what scanners and most tools write);
// `int_counts`: the faces' corner counts as int (polygons of more than 255 corners).
inline std::string ply_float(const PolyMesh& m, bool int_counts = false) {
  std::string s = "ply\nformat binary_little_endian 1.0\nelement vertex " + std::to_string(m.vertices.size()) +
                  "\nproperty float x\nproperty float y\nproperty float z\nelement face " +
                  std::to_string(m.faces.size()) + "\nproperty list " + (int_counts ? "int" : "uchar") +
                  " int vertex_indices\nend_header\n";
  for (const auto& v : m.vertices) {
    put(s, float(v.x), false);
    put(s, float(v.y), false);
    put(s, float(v.z), false);
  }
  for (const auto& f : m.faces) {
    if (int_counts)
      put(s, static_cast<std::int32_t>(f.size()), false);
    else
      put(s, static_cast<std::uint8_t>(f.size()), false);
    for (auto i : f) put(s, static_cast<std::int32_t>(i), false);
  }
  return s;
}

// One polygon of k corners on the unit circle at z = 0, starting at (1, 0): as metro
// reads it, a fan of k - 2 slivers meeting at its first corner.
inline PolyMesh disk_polygon(std::uint32_t k) {
  PolyMesh m;
  m.faces.emplace_back();
  for (std::uint32_t i = 0; i < k; ++i) {
    const double a = 2 * M_PI * i / k;
    m.vertices.push_back({std::cos(a), std::sin(a), 0});
    m.faces[0].push_back(i);
  }
  return m;
}

// The report without its "timing" object (the only part that may vary between runs).
inline std::string without_timing(const std::string& json) {
  auto k = json.find("\"timing\"");
  return k == std::string::npos ? json : json.substr(0, k);
}

// The vertex element of a PLY file (ascii or binary little endian) as columns of doubles
// by property name, and the header's lines: for checking metro's coloured outputs.
struct PlyColumns {
  std::vector<std::string> header;
  std::map<std::string, std::vector<double>> vertex;
  std::uint64_t vertices = 0, faces = 0;
};
inline PlyColumns read_ply_columns(const std::string& path) {
  PlyColumns out;
  const std::string data = read_file(path);
  std::size_t pos = 0;
  std::string format, element;
  std::vector<std::pair<std::string, std::string>> props;  // vertex properties: type, name
  for (;;) {
    const std::size_t e = data.find('\n', pos);
    if (e == std::string::npos) return out;
    std::string line = data.substr(pos, e - pos);
    pos = e + 1;
    out.header.push_back(line);
    std::istringstream in(line);
    std::string word;
    in >> word;
    if (word == "format") in >> format;
    else if (word == "element") {
      std::uint64_t n = 0;
      in >> element >> n;
      (element == "vertex" ? out.vertices : out.faces) = n;
    } else if (word == "property" && element == "vertex") {
      std::string type, name;
      in >> type >> name;
      props.push_back({type, name});
    } else if (word == "end_header") break;
  }
  auto size_of = [](const std::string& type) -> std::size_t {
    if (type == "uchar" || type == "uint8" || type == "char" || type == "int8") return 1;
    if (type == "double" || type == "float64") return 8;
    return 4;
  };
  std::istringstream text(format == "ascii" ? data.substr(pos) : std::string());
  for (std::uint64_t v = 0; v < out.vertices; ++v)
    for (const auto& [type, name] : props) {
      double x = 0;
      if (format == "ascii") {
        text >> x;
      } else {
        const char* b = data.data() + pos;
        if (type == "uchar" || type == "uint8") x = static_cast<unsigned char>(*b);
        else if (type == "float" || type == "float32") { float f; std::memcpy(&f, b, 4); x = f; }
        else if (type == "double" || type == "float64") std::memcpy(&x, b, 8);
        else { std::int32_t i; std::memcpy(&i, b, 4); x = i; }
        pos += size_of(type);
      }
      out.vertex[name].push_back(x);
    }
  return out;
}

}  // namespace metro::test
