// The paper's "raw indexed representation": a list of vertex coordinates and a list of
// triangles given by three indices into it. metro defines a text and a binary variant
// (docs/formats.md):
//   text:   "<vertices> <triangles>" on the first line that is not a '#' comment, then
//           one "x y z" per vertex and one "i j k" per triangle (0-based).
//   binary: "METRORAW", uint32 version (1), uint32 flags (bit 0: float64 coordinates,
//           else float32), uint64 vertex count, uint64 triangle count, the coordinates,
//           then 3 uint32 indices per triangle; all little-endian, nothing after.

#include <cstdio>
#include <cstring>
#include <limits>

#include "metro/io/input_file.h"
#include "metro/io/mesh_reader.h"
#include "io/text_lines.h"

namespace metro {
namespace {

class RawTextReader final : public MeshReader {
public:
  explicit RawTextReader(const std::string& path) : MeshReader(path, MeshFormat::raw_text), in_(path), lines_(in_) {
    in_.skip_utf8_bom();
    if (in_.size() == 0) throw parse_error(path, "empty file");
    if (!lines_.next()) throw parse_error(path, "no counts line (only comments or blank lines)");
    if (lines_.size() != 2) lines_.fail("the raw format's first line must hold the vertex and triangle counts");
    std::int64_t nv = lines_.integer(0, "the vertex count"), nf = lines_.integer(1, "the triangle count");
    if (nv < 0 || nf < 0) lines_.fail("negative vertex or triangle count");
    if (nv > std::numeric_limits<std::uint32_t>::max()) lines_.fail("more than 4294967295 vertices");
    long double need = 6.0L * nv + 6.0L * nf;  // "0 0 0\n" per line at least
    if (need > static_cast<long double>(in_.remaining()))
      lines_.fail("the counts (" + std::to_string(nv) + " vertices, " + std::to_string(nf) +
                  " triangles) need more bytes than the file holds");
    nv_ = static_cast<std::uint64_t>(nv);
    nf_ = static_cast<std::uint64_t>(nf);
  }

  std::uint64_t bytes_read() const override { return in_.offset(); }
  std::uint64_t bytes_total() const override { return in_.size(); }

  bool next(MeshChunk& chunk, std::size_t max_items) override {
    begin_chunk(chunk);
    while (chunk.items() < max_items && (v_ < nv_ || f_ < nf_)) {
      if (!lines_.next())
        lines_.fail_eof(v_ < nv_ ? "truncated: " + std::to_string(nv_ - v_) + " vertices missing"
                                 : "truncated: " + std::to_string(nf_ - f_) + " triangles missing");
      if (lines_.size() != 3)
        lines_.fail(std::string(v_ < nv_ ? "a vertex" : "a triangle") + " line must hold exactly 3 values, not " +
                    std::to_string(lines_.size()));
      if (v_ < nv_) {
        Vec3 p{lines_.number(0, "x"), lines_.number(1, "y"), lines_.number(2, "z")};
        if (!in_range(p)) lines_.fail("vertex " + std::to_string(v_) + " has " + coordinate_problem(p));
        chunk.vertices.push_back(p);
        ++v_;
      } else {
        Face f;
        for (int k = 0; k < 3; ++k) {
          std::int64_t i = lines_.integer(static_cast<std::size_t>(k), "a vertex index");
          if (i < 0 || static_cast<std::uint64_t>(i) >= nv_)
            lines_.fail("triangle " + std::to_string(f_) + ": vertex index " + std::to_string(i) +
                        (i < 0 ? " is negative" : " out of range (" + std::to_string(nv_) + " vertices)"));
          f[k] = static_cast<std::uint32_t>(i);
        }
        chunk.faces.push_back(f);
        ++f_;
      }
    }
    if (v_ == nv_ && f_ == nf_ && chunk.items() == 0 && !checked_) {
      checked_ = true;
      if (lines_.next()) lines_.fail("unexpected data after the last triangle (the counts are too small?)");
    }
    end_chunk(chunk);
    return chunk.items() > 0;
  }

private:
  InputFile in_;
  detail::TextLines lines_;
  std::uint64_t nv_ = 0, nf_ = 0, v_ = 0, f_ = 0;
  bool checked_ = false;
};

class RawBinaryReader final : public MeshReader {
public:
  explicit RawBinaryReader(const std::string& path) : MeshReader(path, MeshFormat::raw_binary), in_(path) {
    if (in_.size() < 32) in_.fail_at_byte(in_.size(), "truncated: a raw binary file needs a 32-byte header");
    const char* h = in_.take(32, "header");
    if (std::memcmp(h, "METRORAW", 8) != 0) in_.fail_at_byte(0, "not a raw binary file: no METRORAW signature");
    std::uint32_t version, flags;
    std::memcpy(&version, h + 8, 4);
    std::memcpy(&flags, h + 12, 4);
    std::memcpy(&nv_, h + 16, 8);
    std::memcpy(&nf_, h + 24, 8);
    if (version != 1) in_.fail_at_byte(8, "unsupported raw binary version " + std::to_string(version));
    if (flags & ~1u) in_.fail_at_byte(12, "unknown raw binary flags " + std::to_string(flags));
    doubles_ = flags & 1u;
    declared_float_ = !doubles_;
    if (nv_ > std::numeric_limits<std::uint32_t>::max()) in_.fail_at_byte(16, "more than 4294967295 vertices");
    long double need = 32.0L + static_cast<long double>(nv_) * (doubles_ ? 24 : 12) + static_cast<long double>(nf_) * 12;
    if (need > static_cast<long double>(in_.size())) {
      char needed[32];
      std::snprintf(needed, sizeof needed, "%.20Lg", need);  // (beyond 2^64 for absurd counts)
      in_.fail_at_byte(in_.size(), "truncated: the header declares " + std::to_string(nv_) + " vertices and " +
                                       std::to_string(nf_) + " triangles (" + needed + " bytes) but the file has " +
                                       std::to_string(in_.size()));
    }
    if (need < static_cast<long double>(in_.size()))
      in_.fail_at_byte(static_cast<std::uint64_t>(need), "data after the last triangle the header declares");
  }

  std::uint64_t bytes_read() const override { return in_.offset(); }
  std::uint64_t bytes_total() const override { return in_.size(); }

  bool next(MeshChunk& chunk, std::size_t max_items) override {
    begin_chunk(chunk);
    while (chunk.items() < max_items && v_ < nv_) {
      std::uint64_t at = in_.offset();
      Vec3 p;
      if (doubles_) {
        double c[3];
        std::memcpy(c, in_.take(24, "a vertex"), 24);
        p = {c[0], c[1], c[2]};
      } else {
        float c[3];
        std::memcpy(c, in_.take(12, "a vertex"), 12);
        p = {c[0], c[1], c[2]};
      }
      if (!in_range(p)) in_.fail_at_byte(at, "vertex " + std::to_string(v_) + " has " + coordinate_problem(p));
      chunk.vertices.push_back(p);
      ++v_;
    }
    while (chunk.items() < max_items && v_ == nv_ && f_ < nf_) {
      std::uint64_t at = in_.offset();
      Face f;
      std::memcpy(f.data(), in_.take(12, "a triangle"), 12);
      for (int k = 0; k < 3; ++k) {
        if (f[k] >= nv_)
          in_.fail_at_byte(at + 4 * static_cast<std::uint64_t>(k),
                           "triangle " + std::to_string(f_) + ": vertex index " + std::to_string(f[k]) +
                               " out of range (" + std::to_string(nv_) + " vertices)");
      }
      chunk.faces.push_back(f);
      ++f_;
    }
    end_chunk(chunk);
    return chunk.items() > 0;
  }

private:
  InputFile in_;
  std::uint64_t nv_ = 0, nf_ = 0, v_ = 0, f_ = 0;
  bool doubles_ = false;
};

}  // namespace

namespace detail {
std::unique_ptr<MeshReader> open_raw(const std::string& path, bool binary) {
  if (binary) return std::make_unique<RawBinaryReader>(path);
  return std::make_unique<RawTextReader>(path);
}
}  // namespace detail

}  // namespace metro
