// OFF reader (Geomview): OFF, COFF, NOFF, CNOFF, STOFF and the other [ST][C][N]OFF
// variants, '#' comments anywhere, counts on the keyword line or the next one. Per-vertex
// colours, normals and texture coordinates and per-face colours are read past.
// 4OFF (homogeneous) and "OFF BINARY" are refused with a clear message.

#include <limits>

#include "metro/io/input_file.h"
#include "metro/io/mesh_reader.h"
#include "io/text_lines.h"

namespace metro {
namespace {

class OffReader final : public MeshReader {
public:
  explicit OffReader(const std::string& path) : MeshReader(path, MeshFormat::off), in_(path), lines_(in_) {
    in_.skip_utf8_bom();
    if (in_.size() == 0) throw parse_error(path, "empty file");
    if (!lines_.next()) throw parse_error(path, "no OFF header (only comments or blank lines)");
    std::string_view key = lines_[0];
    if (key.size() < 3 || key.substr(key.size() - 3) != "OFF") lines_.fail("not an OFF file: no OFF keyword");
    std::string_view prefix = key.substr(0, key.size() - 3);
    std::size_t next = 1;
    for (char c : prefix) {
      if (c == 'S' || c == 'T' || c == 'C' || c == 'N') continue;
      if (c == '4') lines_.fail("4OFF (homogeneous coordinates) is not supported");
      if (c == 'n') {
        std::int64_t dim = lines_.integer(next++, "the dimension of nOFF");
        if (dim != 3) lines_.fail("nOFF with dimension " + std::to_string(dim) + " (only 3 is supported)");
        continue;
      }
      lines_.fail("unknown OFF keyword \"" + std::string(key) + "\"");
    }
    if (next < lines_.size() && lines_[next] == "BINARY") lines_.fail("binary OFF is not supported");
    if (next >= lines_.size()) {
      if (!lines_.next()) lines_.fail_eof("truncated: no vertex and face counts after the OFF keyword");
      next = 0;
    }
    std::int64_t nv = lines_.integer(next, "the vertex count");
    std::int64_t nf = lines_.integer(next + 1, "the face count");
    if (nv < 0 || nf < 0) lines_.fail("negative vertex or face count");
    if (nv > std::numeric_limits<std::uint32_t>::max()) lines_.fail("more than 4294967295 vertices");
    // "0 0 0\n" is the shortest vertex line and "3 0 0 0\n" the shortest face line.
    long double need = 6.0L * nv + 8.0L * nf;
    if (need > static_cast<long double>(in_.remaining()))
      lines_.fail("the counts (" + std::to_string(nv) + " vertices, " + std::to_string(nf) +
                  " faces) need more bytes than the file holds");
    nv_ = static_cast<std::uint64_t>(nv);
    nf_ = static_cast<std::uint64_t>(nf);
  }

  std::uint64_t bytes_read() const override { return in_.offset(); }
  std::uint64_t bytes_total() const override { return in_.size(); }
  std::uint64_t declared_faces() const override { return nf_; }
  std::uint64_t declared_vertices() const override { return nv_; }

  bool next(MeshChunk& chunk, std::size_t max_items) override {
    begin_chunk(chunk);
    while (chunk.items() < max_items && (v_ < nv_ || f_ < nf_)) {
      if (!lines_.next())
        lines_.fail_eof(v_ < nv_ ? "truncated: " + std::to_string(nv_ - v_) + " vertices missing"
                                 : "truncated: " + std::to_string(nf_ - f_) + " faces missing");
      if (v_ < nv_) {
        if (lines_.size() < 3) lines_.fail("vertex " + std::to_string(v_) + " has fewer than 3 coordinates");
        Vec3 p{lines_.number(0, "x"), lines_.number(1, "y"), lines_.number(2, "z")};
        if (!in_range(p)) lines_.fail("vertex " + std::to_string(v_) + " has " + coordinate_problem(p));
        chunk.vertices.push_back(p);
        ++v_;
      } else {
        std::int64_t n = lines_.integer(0, "the face's vertex count");
        if (n < 3) lines_.fail("face " + std::to_string(f_) + " has " + std::to_string(n) + " vertices (at least 3 needed)");
        if (lines_.size() < static_cast<std::size_t>(n) + 1)
          lines_.fail("face " + std::to_string(f_) + " lists fewer than " + std::to_string(n) + " indices");
        poly_.clear();
        for (std::int64_t k = 0; k < n; ++k) {
          std::int64_t idx = lines_.integer(static_cast<std::size_t>(k) + 1, "a vertex index");
          if (idx < 0 || static_cast<std::uint64_t>(idx) >= nv_)
            lines_.fail("face " + std::to_string(f_) + ": vertex index " + std::to_string(idx) +
                        (idx < 0 ? " is negative" : " out of range (" + std::to_string(nv_) + " vertices)"));
          poly_.push_back(static_cast<std::uint32_t>(idx));
        }
        for (std::size_t k = 1; k + 1 < poly_.size(); ++k) chunk.faces.push_back({poly_[0], poly_[k], poly_[k + 1]});
        ++f_;
      }
    }
    if (v_ == nv_ && f_ == nf_ && chunk.items() == 0 && !checked_) {
      checked_ = true;
      if (lines_.next()) lines_.fail("unexpected data after the last face (the counts are too small?)");
    }
    end_chunk(chunk);
    return chunk.items() > 0;
  }

private:
  InputFile in_;
  detail::TextLines lines_;
  std::uint64_t nv_ = 0, nf_ = 0, v_ = 0, f_ = 0;
  std::vector<std::uint32_t> poly_;
  bool checked_ = false;
};

}  // namespace

namespace detail {
std::unique_ptr<MeshReader> open_off(const std::string& path) { return std::make_unique<OffReader>(path); }
}  // namespace detail

}  // namespace metro
