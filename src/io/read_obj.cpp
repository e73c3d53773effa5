// Wavefront OBJ reader: `v` (extra w or colour values read past), `f` with `v`, `v/vt`,
// `v//vn` and `v/vt/vn` corners, negative (relative) indices, polygons fan-triangulated.
// The other statements of the format (vt, vn, g, o, s, usemtl, mtllib, l, p, curves...)
// are read past; a statement the format does not have is an error, so that a file that is
// not OBJ never passes as an empty mesh.

#include <algorithm>
#include <cstring>
#include <limits>

#include "metro/io/input_file.h"
#include "metro/io/mesh_reader.h"
#include "io/text_lines.h"

namespace metro {
namespace {

bool ignored_statement(std::string_view k) {
  static const char* const names[] = {"vt",    "vn",    "vp",    "o",      "g",        "s",        "usemtl",
                                      "mtllib", "l",    "p",     "cstype", "deg",      "bmat",     "step",
                                      "curv",  "curv2", "surf",  "parm",   "trim",     "hole",     "scrv",
                                      "sp",    "end",   "con",   "mg",     "bevel",    "c_interp", "d_interp",
                                      "lod",   "maplib", "usemap", "shadow_obj", "trace_obj", "ctech", "stech"};
  return std::any_of(std::begin(names), std::end(names), [&](const char* n) { return k == n; });
}

class ObjReader final : public MeshReader {
public:
  explicit ObjReader(const std::string& path) : MeshReader(path, MeshFormat::obj), in_(path), lines_(in_) {
    in_.skip_utf8_bom();
    if (in_.size() == 0) throw parse_error(path, "empty file");
  }

  std::uint64_t bytes_read() const override { return in_.offset(); }
  std::uint64_t bytes_total() const override { return in_.size(); }

  bool next(MeshChunk& chunk, std::size_t max_items) override {
    begin_chunk(chunk);
    while (chunk.items() < max_items && lines_.next()) {
      std::string_view k = lines_[0];
      if (k == "v") {
        if (lines_.size() < 4) lines_.fail("a vertex with fewer than 3 coordinates");
        Vec3 p{lines_.number(1, "x"), lines_.number(2, "y"), lines_.number(3, "z")};
        if (!in_range(p)) lines_.fail("vertex " + std::to_string(nv_) + " has " + coordinate_problem(p));
        if (nv_ == std::numeric_limits<std::uint32_t>::max()) lines_.fail("more than 4294967295 vertices");
        chunk.vertices.push_back(p);
        ++nv_;
      } else if (k == "f" || k == "fo") {
        if (lines_.size() < 4)
          lines_.fail("a face with " + std::to_string(lines_.size() - 1) + " vertices (at least 3 needed)");
        poly_.clear();
        for (std::size_t i = 1; i < lines_.size(); ++i) poly_.push_back(corner(lines_[i]));
        for (std::size_t i = 1; i + 1 < poly_.size(); ++i) chunk.faces.push_back({poly_[0], poly_[i], poly_[i + 1]});
      } else if (!ignored_statement(k)) {
        lines_.fail("unknown OBJ statement \"" + std::string(k.substr(0, 40)) + "\" (not an OBJ file?)");
      }
    }
    end_chunk(chunk);
    return chunk.items() > 0;
  }

private:
  // The vertex index of one corner "v[/vt[/vn]]", 0-based, checked.
  std::uint32_t corner(std::string_view t) {
    std::size_t slash = t.find('/');
    std::string_view head = t.substr(0, slash);
    std::int64_t i;
    if (!parse_int64(head, i))
      lines_.fail("expected a vertex index, found \"" + std::string(t.substr(0, 40)) + "\"");
    std::int64_t resolved = i > 0 ? i - 1 : static_cast<std::int64_t>(nv_) + i;
    if (i == 0 || resolved < 0 || resolved >= static_cast<std::int64_t>(nv_))
      lines_.fail("vertex index " + std::to_string(i) + " out of range (" + std::to_string(nv_) +
                  " vertices defined so far)");
    return static_cast<std::uint32_t>(resolved);
  }

  InputFile in_;
  detail::TextLines lines_;
  std::uint64_t nv_ = 0;
  std::vector<std::uint32_t> poly_;
};

}  // namespace

namespace detail {
std::unique_ptr<MeshReader> open_obj(const std::string& path) { return std::make_unique<ObjReader>(path); }
}  // namespace detail

}  // namespace metro
