// STL reader, ascii and binary. STL facets carry their corners inline, so the reader
// yields a triangle soup; the ingest welds corners with identical coordinates into shared
// vertices (out of core, by sorting) so that edges and components mean something.
// Facet normals and the binary attribute word are read past: the winding defines the
// orientation, as in every other format.

#include <cctype>
#include <cstring>

#include "metro/io/input_file.h"
#include "metro/io/mesh_reader.h"

namespace metro {
namespace {

class StlBinaryReader final : public MeshReader {
public:
  explicit StlBinaryReader(const std::string& path) : MeshReader(path, MeshFormat::stl_binary), in_(path) {
    soup_ = true;
    declared_float_ = true;
    if (in_.size() == 0) throw parse_error(path, "empty file");
    if (in_.size() < 84) in_.fail_at_byte(in_.size(), "truncated: a binary STL needs an 84-byte header");
    in_.skip(80, "header");
    std::uint32_t n;
    std::memcpy(&n, in_.take(4, "facet count"), 4);
    count_ = n;
    std::uint64_t expected = 84 + 50 * count_;
    if (in_.size() < expected)
      in_.fail_at_byte(in_.size(), "truncated: the header declares " + std::to_string(count_) + " facets (" +
                                       std::to_string(expected) + " bytes) but the file has " +
                                       std::to_string(in_.size()) + " bytes");
    if (in_.size() > expected)
      in_.fail_at_byte(expected, std::to_string(in_.size() - expected) + " bytes after the last of the " +
                                     std::to_string(count_) + " facets the header declares");
  }

  std::uint64_t bytes_read() const override { return in_.offset(); }
  std::uint64_t declared_faces() const override { return count_; }
  std::uint64_t bytes_total() const override { return in_.size(); }

  bool next(MeshChunk& chunk, std::size_t max_items) override {
    begin_chunk(chunk);
    while (done_ < count_ && chunk.items() < max_items) {
      std::uint64_t at = in_.offset();
      const char* r = in_.take(50, "a facet");
      Triangle t;
      for (int k = 0; k < 3; ++k) {
        float c[3];
        std::memcpy(c, r + 12 + 12 * k, 12);
        t[k] = {c[0], c[1], c[2]};
        if (!in_range(t[k])) in_.fail_at_byte(at, "facet " + std::to_string(done_) + " has " + coordinate_problem(t[k]));
      }
      chunk.soup.push_back(t);
      ++done_;
    }
    end_chunk(chunk);
    return chunk.items() > 0;
  }

private:
  InputFile in_;
  std::uint64_t count_ = 0, done_ = 0;
};

class StlAsciiReader final : public MeshReader {
public:
  explicit StlAsciiReader(const std::string& path) : MeshReader(path, MeshFormat::stl_ascii), in_(path) {
    in_.skip_utf8_bom();
    soup_ = true;
    if (in_.size() == 0) throw parse_error(path, "empty file");
  }

  std::uint64_t bytes_read() const override { return in_.offset(); }
  std::uint64_t bytes_total() const override { return in_.size(); }

  bool next(MeshChunk& chunk, std::size_t max_items) override {
    begin_chunk(chunk);
    while (chunk.items() < max_items) {
      std::string_view t = in_.token();
      if (t.empty()) {
        if (in_solid_) in_.fail_at_line("truncated: no endsolid");
        if (!seen_solid_) in_.fail_at_line("not an ascii STL file: no \"solid\"");
        break;
      }
      if (!in_solid_) {
        if (!keyword(t, "solid")) in_.fail_at_line("expected \"solid\", found \"" + std::string(t.substr(0, 40)) + "\"");
        in_.skip_line();  // the solid's name
        in_solid_ = seen_solid_ = true;
        continue;
      }
      if (keyword(t, "endsolid")) {
        in_.skip_line();
        in_solid_ = false;
        continue;
      }
      if (!keyword(t, "facet")) in_.fail_at_line("expected \"facet\" or \"endsolid\", found \"" + std::string(t.substr(0, 40)) + "\"");
      expect("normal");
      for (int k = 0; k < 3; ++k) number();
      expect("outer");
      expect("loop");
      corners_.clear();
      for (;;) {
        std::string_view w = word();
        if (keyword(w, "endloop")) break;
        if (!keyword(w, "vertex")) in_.fail_at_line("expected \"vertex\" or \"endloop\", found \"" + std::string(w.substr(0, 40)) + "\"");
        Vec3 p{number(), number(), number()};
        if (!in_range(p)) in_.fail_at_line("a vertex with " + coordinate_problem(p));
        corners_.push_back(p);
      }
      expect("endfacet");
      if (corners_.size() < 3) in_.fail_at_line("a facet with " + std::to_string(corners_.size()) + " vertices");
      for (std::size_t k = 1; k + 1 < corners_.size(); ++k) chunk.soup.push_back({corners_[0], corners_[k], corners_[k + 1]});
    }
    end_chunk(chunk);
    return chunk.items() > 0;
  }

private:
  std::string_view word() {
    std::string_view t = in_.token();
    if (t.empty()) in_.fail_at_line("truncated: the file ends inside a facet");
    return t;
  }
  // A keyword in any case (SOLID, Facet, ...), as STL writers differ.
  static bool keyword(std::string_view t, const char* w) {
    std::size_t k = 0;
    for (; w[k]; ++k)
      if (k >= t.size() || std::tolower(static_cast<unsigned char>(t[k])) != w[k]) return false;
    return k == t.size();
  }
  void expect(const char* w) {
    std::string_view t = word();
    if (!keyword(t, w)) in_.fail_at_line(std::string("expected \"") + w + "\", found \"" + std::string(t.substr(0, 40)) + "\"");
  }
  double number() {
    std::string_view t = word();
    double v;
    if (!parse_double(t, v)) in_.fail_at_line("expected a number, found \"" + std::string(t.substr(0, 40)) + "\"");
    return v;
  }

  InputFile in_;
  bool in_solid_ = false, seen_solid_ = false;
  std::vector<Vec3> corners_;
};

}  // namespace

namespace detail {
std::unique_ptr<MeshReader> open_stl(const std::string& path, bool binary) {
  if (binary) return std::make_unique<StlBinaryReader>(path);
  return std::make_unique<StlAsciiReader>(path);
}
}  // namespace detail

}  // namespace metro
