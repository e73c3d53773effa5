#pragma once
// Streaming mesh readers. A reader yields the file's vertices and triangles in bounded
// chunks, in file order, so that one pass over any file takes memory independent of
// its size. Formats (docs/formats.md): PLY (ascii, binary little/big endian), OFF, OBJ,
// STL (ascii, binary), OpenInventor 2.x ascii and the paper's raw indexed format (text
// and binary). The format is recognised by content; the extension is only a hint.
//
// Faces are the triangles after fan triangulation of each polygon (v0, vi, vi+1), numbered
// in file order. Every index is checked against the vertex count before it is returned,
// every coordinate is checked to be finite, every count against the file size: a bad file
// throws ParseError with the line (text) or byte (binary) of the problem.

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "metro/core/vec.h"

namespace metro {

// The coordinates metro accepts (docs/formats.md): finite, of magnitude at most
// kMaxCoordinate, so that every square, area, volume and exact sum of a comparison stays
// finite (the fourth powers of the RMS's sums included). A vertex beyond it is an input
// error naming the vertex.
constexpr double kMaxCoordinate = 1e30;
inline bool in_range(const Vec3& p) {
  return std::fabs(p.x) <= kMaxCoordinate && std::fabs(p.y) <= kMaxCoordinate && std::fabs(p.z) <= kMaxCoordinate;
}
// What is wrong with a vertex that is not in_range: "a non-finite coordinate" or "a
// coordinate beyond +-1e30 (metro's range)".
inline std::string coordinate_problem(const Vec3& p) {
  if (!is_finite(p)) return "a non-finite coordinate";
  return "a coordinate beyond +-1e30 (metro's range)";
}

// Elements (vertices or faces) a reader's caller asks for at a time: what bounds the
// streaming passes' memory.
constexpr std::size_t kReadChunk = std::size_t(1) << 16;

enum class MeshFormat {
  ply_ascii,
  ply_binary_little_endian,
  ply_binary_big_endian,
  off,
  obj,
  stl_ascii,
  stl_binary,
  inventor,
  raw_text,
  raw_binary,
};

const char* format_name(MeshFormat f);

// One piece of a file. Vertex i of `vertices` has the global index first_vertex + i.
// Indexed formats fill `faces` with global vertex indices; STL, whose facets carry their
// corners inline, fills `soup` instead (topology is recovered later by welding corners
// with identical coordinates).
struct MeshChunk {
  std::uint64_t first_vertex = 0;
  std::uint64_t first_face = 0;
  std::vector<Vec3> vertices;
  std::vector<Face> faces;
  std::vector<Triangle> soup;

  void clear() {
    vertices.clear();
    faces.clear();
    soup.clear();
  }
  std::size_t items() const { return vertices.size() + faces.size() + soup.size(); }
};

class MeshReader {
public:
  virtual ~MeshReader() = default;

  MeshFormat format() const { return format_; }
  const std::string& path() const { return path_; }
  // True for triangle soups (STL): chunks carry `soup`, never `vertices`/`faces`.
  bool soup() const { return soup_; }
  // Whether every coordinate the format stores is a 32-bit float (PLY float properties,
  // binary STL, raw binary float32): such coordinates are rounded to float on input.
  bool declared_float() const { return declared_float_; }

  // Clears `chunk` and fills it with the next items of the file: at most about
  // `max_items` vertices plus triangles (a polygon is never split across chunks).
  // Returns false, with `chunk` empty, once the whole file has been read.
  virtual bool next(MeshChunk& chunk, std::size_t max_items) = 0;

  // The faces (polygons) the header declares, or 0 where the format declares none (for the
  // scratch estimate: pipeline/disk_plan.h).
  virtual std::uint64_t declared_faces() const { return 0; }
  // The vertices the header declares, or 0 where the format declares none (likewise).
  virtual std::uint64_t declared_vertices() const { return 0; }

  // Progress through the file, in bytes.
  virtual std::uint64_t bytes_read() const = 0;
  virtual std::uint64_t bytes_total() const = 0;

  // Vertices and triangles returned so far (totals after the last next()).
  std::uint64_t vertices_read() const { return vertices_read_; }
  std::uint64_t faces_read() const { return faces_read_; }

protected:
  MeshReader(std::string path, MeshFormat format) : path_(std::move(path)), format_(format) {}
  // Bookkeeping helpers for implementations.
  void begin_chunk(MeshChunk& c) {
    c.clear();
    c.first_vertex = vertices_read_;
    c.first_face = faces_read_;
  }
  void end_chunk(const MeshChunk& c) {
    vertices_read_ += c.vertices.size();
    faces_read_ += c.faces.size() + c.soup.size();
  }

  std::string path_;
  MeshFormat format_;
  bool soup_ = false;
  bool declared_float_ = false;

private:
  std::uint64_t vertices_read_ = 0;
  std::uint64_t faces_read_ = 0;
};

// Recognises the format of `path` from its first bytes (and size, for binary STL), using
// the extension only to break ties. Throws ParseError for a missing, empty or
// unrecognised file.
MeshFormat detect_format(const std::string& path);

// How a range image (a PLY `range_grid`, docs/formats.md "Range grids") becomes
// triangles: a triangle with an edge longer than grid_max_edge x the median grid edge (a
// depth jump) is dropped; 0 keeps every triangle.
constexpr double kDefaultGridMaxEdge = 4.0;
// A rigid or affine placement of a mesh (--transform-a/-b, --align): p' = M [p; 1], M
// row-major 4 x 4 with a last row of 0 0 0 1, applied in double as the file is read. One
// of negative determinant (a mirror) also reverses every face, so that the outside stays
// the outside.
struct Transform {
  std::array<double, 16> m{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  bool identity() const;
  double determinant() const;  // of the linear part
  Vec3 apply(const Vec3& p) const;
  // 16 numbers (spaces or commas between them); UsageError naming `what` unless they are
  // 16 finite numbers with a last row of 0 0 0 1 and a linear part that is not singular.
  static Transform parse(const std::string& text, const std::string& what);
  std::string to_string() const;  // the 16 numbers, shortest round trip, spaces between
};
struct ReadOptions {
  double grid_max_edge = kDefaultGridMaxEdge;
  // Files read transformed, by absolute path.
  std::vector<std::pair<std::string, Transform>> transforms;
  const Transform* transform_of(const std::string& path) const;
};
// The options every reader of this process takes: one run reads each file the same way
// wherever it opens it (the ingest, the disk plan, the coloured outputs). Set once by the
// command line (and by a query, from the run file) before any reading.
void set_read_options(const ReadOptions& o);

// Opens a reader for `path` (format detected as above). The header, if any, is parsed and
// checked here.
std::unique_ptr<MeshReader> open_mesh(const std::string& path);

// Reads a whole mesh into memory: for tests, tools and small meshes only. Soups are
// welded (identical coordinates share one vertex).
struct IndexedMesh {
  std::vector<Vec3> vertices;
  std::vector<Face> faces;
};
IndexedMesh read_mesh(const std::string& path);

namespace detail {
std::unique_ptr<MeshReader> open_ply(const std::string& path, const ReadOptions& options);
std::unique_ptr<MeshReader> open_off(const std::string& path);
std::unique_ptr<MeshReader> open_obj(const std::string& path);
std::unique_ptr<MeshReader> open_stl(const std::string& path, bool binary);
std::unique_ptr<MeshReader> open_inventor(const std::string& path);
std::unique_ptr<MeshReader> open_raw(const std::string& path, bool binary);
// `inner`'s mesh placed by `t` (ReadOptions::transforms).
std::unique_ptr<MeshReader> transformed(std::unique_ptr<MeshReader> inner, const Transform& t);

}  // namespace detail

}  // namespace metro
