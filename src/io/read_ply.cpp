// PLY reader (Turk's format, as written by Stanford's tools, vcglib, MeshLab, Open3D...).
// ascii, binary_little_endian and binary_big_endian; every scalar type for properties,
// list counts and indices; any property order; extra elements and properties skipped;
// `vertex_indices` or `vertex_index`; polygons fan-triangulated; `tristrips` unrolled;
// CRLF header lines; `comment` and `obj_info` lines. The binary body starts right after
// the "end_header\n" (or "\r\n"): no whitespace after the header is skipped.

#include <algorithm>
#include <cstdio>
#include <cmath>
#include <cstring>
#include <limits>
#include <optional>

#include "metro/io/input_file.h"
#include "metro/io/mesh_reader.h"
#include "io/range_grid.h"

namespace metro {
namespace {

enum class PlyType { i8, u8, i16, u16, i32, u32, f32, f64 };

bool parse_type(const std::string& s, PlyType& t) {
  static const struct {
    const char* name;
    PlyType type;
  } names[] = {{"char", PlyType::i8},    {"int8", PlyType::i8},     {"uchar", PlyType::u8},
               {"uint8", PlyType::u8},   {"short", PlyType::i16},   {"int16", PlyType::i16},
               {"ushort", PlyType::u16}, {"uint16", PlyType::u16},  {"int", PlyType::i32},
               {"int32", PlyType::i32},  {"uint", PlyType::u32},    {"uint32", PlyType::u32},
               {"float", PlyType::f32},  {"float32", PlyType::f32}, {"double", PlyType::f64},
               {"float64", PlyType::f64}};
  for (const auto& n : names) {
    if (s == n.name) {
      t = n.type;
      return true;
    }
  }
  return false;
}

std::size_t type_size(PlyType t) {
  switch (t) {
    case PlyType::i8:
    case PlyType::u8: return 1;
    case PlyType::i16:
    case PlyType::u16: return 2;
    case PlyType::i32:
    case PlyType::u32:
    case PlyType::f32: return 4;
    case PlyType::f64: return 8;
  }
  return 0;
}

bool is_integer(PlyType t) { return t != PlyType::f32 && t != PlyType::f64; }

struct Property {
  std::string name;
  bool list = false;
  PlyType type = PlyType::f32;        // value type (element type of a list)
  PlyType count_type = PlyType::u8;   // list count type
};

struct Element {
  std::string name;
  std::uint64_t count = 0;
  std::vector<Property> props;
  std::uint64_t header_line = 0;
  bool fixed_size() const {
    for (const auto& p : props)
      if (p.list) return false;
    return true;
  }
  std::size_t min_binary_size() const {
    std::size_t s = 0;
    for (const auto& p : props) s += p.list ? type_size(p.count_type) : type_size(p.type);
    return s;
  }
  int find(const char* n) const {
    for (std::size_t i = 0; i < props.size(); ++i)
      if (props[i].name == n) return static_cast<int>(i);
    return -1;
  }
};

enum class Encoding { ascii, little, big };

inline bool host_little() {
  const std::uint16_t one = 1;
  unsigned char b;
  std::memcpy(&b, &one, 1);
  return b == 1;
}

template <class T>
inline T load(const char* p, bool swap) {
  T v;
  if (!swap) {
    std::memcpy(&v, p, sizeof(T));
    return v;
  }
  char tmp[sizeof(T)];
  for (std::size_t i = 0; i < sizeof(T); ++i) tmp[i] = p[sizeof(T) - 1 - i];
  std::memcpy(&v, tmp, sizeof(T));
  return v;
}

// A binary scalar as double (exact for every PLY type).
inline double load_as_double(const char* p, PlyType t, bool swap) {
  switch (t) {
    case PlyType::i8: return static_cast<double>(load<std::int8_t>(p, false));
    case PlyType::u8: return static_cast<double>(load<std::uint8_t>(p, false));
    case PlyType::i16: return static_cast<double>(load<std::int16_t>(p, swap));
    case PlyType::u16: return static_cast<double>(load<std::uint16_t>(p, swap));
    case PlyType::i32: return static_cast<double>(load<std::int32_t>(p, swap));
    case PlyType::u32: return static_cast<double>(load<std::uint32_t>(p, swap));
    case PlyType::f32: return static_cast<double>(load<float>(p, swap));
    case PlyType::f64: return load<double>(p, swap);
  }
  return 0;
}

inline std::int64_t load_as_int(const char* p, PlyType t, bool swap) {
  switch (t) {
    case PlyType::i8: return load<std::int8_t>(p, false);
    case PlyType::u8: return load<std::uint8_t>(p, false);
    case PlyType::i16: return load<std::int16_t>(p, swap);
    case PlyType::u16: return load<std::uint16_t>(p, swap);
    case PlyType::i32: return load<std::int32_t>(p, swap);
    case PlyType::u32: return load<std::uint32_t>(p, swap);
    default: return 0;  // float index types are refused in the header
  }
}

std::vector<std::string> split_words(const std::string& line) {
  std::vector<std::string> w;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    std::size_t j = i;
    while (j < line.size() && line[j] != ' ' && line[j] != '\t') ++j;
    if (j > i) w.push_back(line.substr(i, j - i));
    i = j;
  }
  return w;
}

class PlyReader final : public MeshReader {
public:
  PlyReader(const std::string& path, const ReadOptions& options)
      : MeshReader(path, MeshFormat::ply_ascii), in_(path), grid_max_edge_(options.grid_max_edge) {
    in_.skip_utf8_bom();
    parse_header();
  }

  std::uint64_t bytes_read() const override { return in_.offset(); }
  std::uint64_t bytes_total() const override { return in_.size(); }
  // (A range image: at most two triangles a cell.)
  std::uint64_t declared_faces() const override {
    if (face_element_ >= 0) return elements_[face_element_].count;
    return grid_element_ >= 0 ? 2 * (grid_rows_ - 1) * (grid_cols_ - 1) : 0;
  }
  std::uint64_t declared_vertices() const override {
    return vertex_element_ >= 0 ? elements_[vertex_element_].count : 0;
  }

  bool next(MeshChunk& chunk, std::size_t max_items) override {
    begin_chunk(chunk);
    while (element_ < elements_.size() && chunk.items() < max_items) {
      const Element& e = elements_[element_];
      if (item_ == e.count) {
        ++element_;
        item_ = 0;
        continue;
      }
      if (static_cast<int>(element_) == vertex_element_) {
        read_vertices(e, chunk, max_items);
      } else if (static_cast<int>(element_) == face_element_) {
        read_faces(e, chunk, max_items, false);
      } else if (static_cast<int>(element_) == strip_element_) {
        read_faces(e, chunk, max_items, true);
      } else if (static_cast<int>(element_) == grid_element_) {
        read_grid(e, chunk, max_items);
      } else {
        skip_element(e);
      }
    }
    if (element_ == elements_.size() && chunk.items() == 0) check_trailing();
    end_chunk(chunk);
    return chunk.items() > 0;
  }

private:
  [[noreturn]] void header_error(const std::string& what) const {
    throw parse_error_at_line(path_, header_line_, what);
  }

  void parse_header() {
    std::string line;
    if (!in_.read_line(line)) throw parse_error(path_, "empty file");
    header_line_ = 1;
    while (!line.empty() && (line.back() == ' ' || line.back() == '\t')) line.pop_back();  // "ply " too
    if (line != "ply") header_error("not a PLY file: the first line is not \"ply\"");
    bool have_format = false;
    for (;;) {
      if (!in_.read_line(line)) {
        throw parse_error_at_line(path_, header_line_, "missing end_header: the file ends inside the PLY header");
      }
      ++header_line_;
      auto w = split_words(line);
      if (w.empty()) continue;
      const std::string& k = w[0];
      if (k == "obj_info" && w.size() == 3 && (w[1] == "num_cols" || w[1] == "num_rows")) {
        std::uint64_t n = 0;
        if (!parse_uint64(w[2], n) || n == 0 || n > (std::uint64_t(1) << 20))
          header_error("obj_info " + w[1] + " \"" + w[2] + "\" is not a grid size from 1 to 1048576");
        (w[1] == "num_cols" ? grid_cols_ : grid_rows_) = n;
        continue;
      }
      if (k == "comment" || k == "obj_info") continue;  // any length (up to InputFile's 64 MiB a line)
      if (line.size() > 65536) header_error("header line longer than 65536 bytes (binary data before end_header?)");
      if (k == "format") {
        if (w.size() != 3) header_error("malformed format line: \"" + line + "\"");
        if (w[1] == "ascii") encoding_ = Encoding::ascii;
        else if (w[1] == "binary_little_endian") encoding_ = Encoding::little;
        else if (w[1] == "binary_big_endian") encoding_ = Encoding::big;
        else header_error("unknown PLY format \"" + w[1] + "\"");
        have_format = true;
      } else if (k == "element") {
        if (w.size() != 3) header_error("malformed element line: \"" + line + "\"");
        Element e;
        e.name = w[1];
        if (!parse_uint64(w[2], e.count)) header_error("element count \"" + w[2] + "\" is not a non-negative integer");
        e.header_line = header_line_;
        elements_.push_back(std::move(e));
      } else if (k == "property") {
        if (elements_.empty()) header_error("property before any element");
        Property p;
        if (w.size() >= 2 && w[1] == "list") {
          if (w.size() != 5) header_error("malformed list property: \"" + line + "\"");
          p.list = true;
          if (!parse_type(w[2], p.count_type)) header_error("unknown list count type \"" + w[2] + "\"");
          if (!is_integer(p.count_type)) header_error("list count type \"" + w[2] + "\" is not an integer type");
          if (!parse_type(w[3], p.type)) header_error("unknown list item type \"" + w[3] + "\"");
          p.name = w[4];
        } else {
          if (w.size() != 3) header_error("malformed property line: \"" + line + "\"");
          if (!parse_type(w[1], p.type)) header_error("unknown property type \"" + w[1] + "\"");
          p.name = w[2];
        }
        elements_.back().props.push_back(std::move(p));
      } else if (k == "end_header") {
        if (w.size() != 1) header_error("malformed end_header line");
        break;
      } else {
        header_error("unknown PLY header line \"" + line.substr(0, 60) + "\" (is end_header missing?)");
      }
    }
    if (!have_format) header_error("no format line in the PLY header");
    swap_ = (encoding_ == Encoding::little) != host_little();
    format_ = encoding_ == Encoding::ascii    ? MeshFormat::ply_ascii
              : encoding_ == Encoding::little ? MeshFormat::ply_binary_little_endian
                                              : MeshFormat::ply_binary_big_endian;
    body_start_ = in_.offset();
    resolve_elements();
  }

  // The header's elements: which are the vertices, the faces, the strips, the range grid;
  // their declared counts against the body's size.
  void resolve_elements() {
    for (std::size_t i = 0; i < elements_.size(); ++i) {
      const Element& e = elements_[i];
      if (e.name == "vertex") {
        if (vertex_element_ >= 0) throw parse_error_at_line(path_, e.header_line, "a second vertex element");
        vertex_element_ = static_cast<int>(i);
        vx_ = e.find("x");
        vy_ = e.find("y");
        vz_ = e.find("z");
        if (vx_ < 0 || vy_ < 0 || vz_ < 0)
          throw parse_error_at_line(path_, e.header_line, "the vertex element lacks an x, y or z property");
        for (int id : {vx_, vy_, vz_}) {
          if (e.props[id].list)
            throw parse_error_at_line(path_, e.header_line, "vertex coordinate " + e.props[id].name + " is a list");
        }
        declared_float_ = e.props[vx_].type == PlyType::f32 && e.props[vy_].type == PlyType::f32 &&
                          e.props[vz_].type == PlyType::f32;
        if (e.count > std::numeric_limits<std::uint32_t>::max())
          throw parse_error_at_line(path_, e.header_line, "more than 4294967295 vertices");
        vertex_count_ = e.count;
      } else if (e.name == "face" || e.name == "tristrips") {
        bool strip = e.name == "tristrips";
        if ((strip ? strip_element_ : face_element_) >= 0)
          throw parse_error_at_line(path_, e.header_line, "a second " + e.name + " element");
        int idx = e.find("vertex_indices");
        if (idx < 0) idx = e.find("vertex_index");
        if (idx < 0)
          throw parse_error_at_line(path_, e.header_line, "the " + e.name + " element has no vertex_indices list");
        if (!e.props[idx].list)
          throw parse_error_at_line(path_, e.header_line, e.props[idx].name + " is not a list property");
        if (!is_integer(e.props[idx].type))
          throw parse_error_at_line(path_, e.header_line, "vertex indices of a floating-point type");
        (strip ? strip_element_ : face_element_) = static_cast<int>(i);
        (strip ? strip_index_prop_ : face_index_prop_) = idx;
      } else if (e.name == "range_grid") {
        check_range_grid(e, static_cast<int>(i));
      }
    }
    // A range image is read as its grid's triangles, unless the file has faces of its own.
    if (face_element_ >= 0 || strip_element_ >= 0) {
      grid_element_ = -1;
      grid_.reset();
    }

    // Declared counts against the size of the body, before anything is read or allocated.
    long double need = 0;
    for (const auto& e : elements_) {
      long double per = encoding_ == Encoding::ascii ? 2.0L * static_cast<long double>(e.props.size())
                                                     : static_cast<long double>(e.min_binary_size());
      need += per * static_cast<long double>(e.count);
    }
    std::uint64_t body = in_.size() - body_start_;
    if (need > static_cast<long double>(body)) {
      char needed[32];
      std::snprintf(needed, sizeof needed, "%.4Lg", need);  // (beyond 2^64 for absurd counts)
      throw parse_error_at_byte(path_, body_start_,
                                std::string("the header declares elements needing at least ") + needed +
                                    " bytes, but only " + std::to_string(body) + " bytes follow end_header");
    }
  }

  // ---- value access, ascii or binary ----
  [[noreturn]] void truncated(const Element& e) const {
    in_.fail_at_byte("truncated: the file ends inside " + e.name + " " + std::to_string(item_) + " of " +
                     std::to_string(e.count));
  }

  const char* bytes(std::size_t n, const Element& e) {
    const char* p = in_.try_take(n);
    if (!p) truncated(e);
    return p;
  }

  std::string_view ascii_token(const Element& e) {
    std::string_view t = in_.token(true);
    if (t.empty())
      in_.fail_at_line("truncated: the file ends inside " + e.name + " " + std::to_string(item_) + " of " +
                       std::to_string(e.count));
    return t;
  }

  double ascii_number(const Element& e, const Property& p) {
    std::string_view t = ascii_token(e);
    double v;
    if (!parse_double(t, v))
      in_.fail_at_line("expected a number for " + e.name + " property " + p.name + ", found \"" +
                       std::string(t.substr(0, 40)) + "\"");
    return v;
  }

  std::int64_t ascii_integer(const Element& e, const char* what) {
    std::string_view t = ascii_token(e);
    std::int64_t v;
    if (!parse_int64(t, v))
      in_.fail_at_line(std::string("expected an integer ") + what + " in " + e.name + " " +
                       std::to_string(item_) + ", found \"" + std::string(t.substr(0, 40)) + "\"");
    return v;
  }

  // Reads (and discards) one property value of the current item.
  void skip_property(const Element& e, const Property& p) {
    if (encoding_ == Encoding::ascii) {
      if (p.list) {
        std::int64_t n = ascii_integer(e, "list count");
        if (n < 0) in_.fail_at_line("negative list count in " + e.name + " " + std::to_string(item_));
        for (std::int64_t i = 0; i < n; ++i) ascii_number(e, p);
      } else {
        ascii_number(e, p);
      }
    } else if (p.list) {
      std::uint64_t at = in_.offset();
      std::int64_t n = load_as_int(bytes(type_size(p.count_type), e), p.count_type, swap_);
      if (n < 0) in_.fail_at_byte(at, "negative list count in " + e.name + " " + std::to_string(item_));
      std::uint64_t len = static_cast<std::uint64_t>(n) * type_size(p.type);
      if (len > in_.remaining()) truncated(e);
      in_.skip(len, "list");
    } else {
      bytes(type_size(p.type), e);
    }
  }

  void read_vertices(const Element& e, MeshChunk& chunk, std::size_t max_items) {
    const bool fixed = encoding_ != Encoding::ascii && e.fixed_size();
    std::size_t rec = e.min_binary_size();
    std::size_t ox = 0, oy = 0, oz = 0;
    if (fixed) {
      std::size_t off = 0;
      for (std::size_t i = 0; i < e.props.size(); ++i) {
        if (static_cast<int>(i) == vx_) ox = off;
        if (static_cast<int>(i) == vy_) oy = off;
        if (static_cast<int>(i) == vz_) oz = off;
        off += type_size(e.props[i].type);
      }
    }
    const PlyType tx = e.props[vx_].type, ty = e.props[vy_].type, tz = e.props[vz_].type;
    while (item_ < e.count && chunk.items() < max_items) {
      std::uint64_t at = in_.offset();
      Vec3 v;
      if (fixed) {
        const char* r = bytes(rec, e);
        v = {load_as_double(r + ox, tx, swap_), load_as_double(r + oy, ty, swap_), load_as_double(r + oz, tz, swap_)};
      } else {
        for (std::size_t i = 0; i < e.props.size(); ++i) {
          const Property& p = e.props[i];
          int ii = static_cast<int>(i);
          if (ii != vx_ && ii != vy_ && ii != vz_) {
            skip_property(e, p);
            continue;
          }
          double val = encoding_ == Encoding::ascii ? ascii_number(e, p)
                                                    : load_as_double(bytes(type_size(p.type), e), p.type, swap_);
          // A float property holds a float: round the text to it, as a binary file would.
          if (p.type == PlyType::f32) val = static_cast<double>(static_cast<float>(val));
          (ii == vx_ ? v.x : ii == vy_ ? v.y : v.z) = val;
        }
      }
      if (!in_range(v)) {
        std::string what = "vertex " + std::to_string(item_) + " has " + coordinate_problem(v);
        if (encoding_ == Encoding::ascii) in_.fail_at_line(what);
        in_.fail_at_byte(at, what);
      }
      chunk.vertices.push_back(v);
      if (grid_) grid_->points().push_back(v);
      ++item_;
    }
  }

  void read_faces(const Element& e, MeshChunk& chunk, std::size_t max_items, bool strip) {
    const int index_prop = strip ? strip_index_prop_ : face_index_prop_;
    const bool ascii = encoding_ == Encoding::ascii;
    while (item_ < e.count && chunk.items() < max_items) {
      for (std::size_t i = 0; i < e.props.size(); ++i) {
        const Property& p = e.props[i];
        if (static_cast<int>(i) != index_prop) {
          skip_property(e, p);
          continue;
        }
        std::uint64_t at = in_.offset();
        std::int64_t n = ascii ? ascii_integer(e, "vertex count")
                               : load_as_int(bytes(type_size(p.count_type), e), p.count_type, swap_);
        if (!strip && n < 3) {
          std::string what = "face " + std::to_string(item_) + " has " + std::to_string(n) + " vertices (at least 3 needed)";
          if (ascii) in_.fail_at_line(what);
          in_.fail_at_byte(at, what);
        }
        if (n < 0) {
          std::string what = "negative list count in " + e.name + " " + std::to_string(item_);
          if (ascii) in_.fail_at_line(what);
          in_.fail_at_byte(at, what);
        }
        if (!ascii && static_cast<std::uint64_t>(n) * type_size(p.type) > in_.remaining()) truncated(e);
        poly_.clear();
        for (std::int64_t k = 0; k < n; ++k) {
          std::uint64_t iat = in_.offset();
          std::int64_t idx = ascii ? ascii_integer(e, "vertex index")
                                   : load_as_int(bytes(type_size(p.type), e), p.type, swap_);
          if (strip && idx == -1) {
            poly_.push_back(-1);
            continue;
          }
          if (idx < 0 || static_cast<std::uint64_t>(idx) >= vertex_count_) {
            std::string what = e.name + " " + std::to_string(item_) + ": vertex index " + std::to_string(idx) +
                               (idx < 0 ? " is negative" : " out of range (" + std::to_string(vertex_count_) + " vertices)");
            if (ascii) in_.fail_at_line(what);
            in_.fail_at_byte(iat, what);
          }
          poly_.push_back(idx);
        }
        if (strip) emit_strip(chunk);
        else emit_fan(chunk);
      }
      ++item_;
    }
  }

  void emit_fan(MeshChunk& chunk) {
    for (std::size_t k = 1; k + 1 < poly_.size(); ++k) {
      chunk.faces.push_back({static_cast<std::uint32_t>(poly_[0]), static_cast<std::uint32_t>(poly_[k]),
                             static_cast<std::uint32_t>(poly_[k + 1])});
    }
  }

  // Triangle strips: -1 restarts a strip; odd triangles are flipped to keep the winding;
  // triangles with a repeated index are the strip's own joints and are dropped.
  void emit_strip(MeshChunk& chunk) {
    std::size_t start = 0;
    for (std::size_t k = 0; k <= poly_.size(); ++k) {
      if (k < poly_.size() && poly_[k] != -1) continue;
      for (std::size_t i = start + 2; i < k; ++i) {
        auto a = static_cast<std::uint32_t>(poly_[i - 2]), b = static_cast<std::uint32_t>(poly_[i - 1]),
             c = static_cast<std::uint32_t>(poly_[i]);
        if (a == b || b == c || a == c) continue;
        if ((i - start) % 2 == 0) chunk.faces.push_back({a, b, c});
        else chunk.faces.push_back({b, a, c});
      }
      start = k + 1;
    }
  }

  // ---- range grids (docs/formats.md, "Range grids") ----
  void check_range_grid(const Element& e, int i) {
    const int idx = e.find("vertex_indices");
    if (idx < 0 || !e.props[idx].list || !is_integer(e.props[idx].type))
      throw parse_error_at_line(path_, e.header_line, "the range_grid element has no integer vertex_indices list");
    if (vertex_element_ < 0)
      throw parse_error_at_line(path_, e.header_line, "the range_grid element comes before the vertex element");
    if (grid_cols_ == 0 || grid_rows_ == 0)
      throw parse_error_at_line(path_, e.header_line,
                                "a range_grid element needs the grid's size: obj_info num_cols and num_rows lines");
    if (grid_cols_ * grid_rows_ != e.count)
      throw parse_error_at_line(path_, e.header_line,
                                "the range_grid has " + std::to_string(e.count) + " cells, not num_cols x num_rows = " +
                                    std::to_string(grid_cols_) + " x " + std::to_string(grid_rows_));
    grid_element_ = i;
    grid_index_prop_ = idx;
    grid_.emplace(grid_cols_, grid_rows_, grid_max_edge_);
  }

  // The whole grid read at the first call, then its triangles given out in chunks.
  void read_grid(const Element& e, MeshChunk& chunk, std::size_t max_items) {
    if (!grid_read_) {
      read_grid_cells(e);
      grid_read_ = true;
      grid_->start();
    }
    const std::size_t others = chunk.vertices.size() + chunk.soup.size();
    if (grid_->emit(chunk.faces, max_items > others ? max_items - others : 0)) {
      item_ = e.count;  // done
      grid_.reset();
    }
  }

  void read_grid_cells(const Element& e) {
    const bool ascii = encoding_ == Encoding::ascii;
    std::vector<std::int64_t>& cells = grid_->cells();
    cells.assign(e.count, -1);
    for (item_ = 0; item_ < e.count; ++item_) {
      for (std::size_t i = 0; i < e.props.size(); ++i) {
        const Property& p = e.props[i];
        if (static_cast<int>(i) != grid_index_prop_) {
          skip_property(e, p);
          continue;
        }
        const std::uint64_t at = in_.offset();
        const std::int64_t n = ascii ? ascii_integer(e, "point count")
                                     : load_as_int(bytes(type_size(p.count_type), e), p.count_type, swap_);
        if (n != 0 && n != 1) {
          const std::string what = "range_grid cell " + std::to_string(item_) + " has " + std::to_string(n) +
                                   " points (a cell holds 0 or 1)";
          if (ascii) in_.fail_at_line(what);
          in_.fail_at_byte(at, what);
        }
        if (n == 0) continue;
        const std::uint64_t iat = in_.offset();
        const std::int64_t idx = ascii ? ascii_integer(e, "vertex index")
                                       : load_as_int(bytes(type_size(p.type), e), p.type, swap_);
        if (idx < 0 || static_cast<std::uint64_t>(idx) >= vertex_count_) {
          const std::string what =
              "range_grid cell " + std::to_string(item_) + ": vertex index " + std::to_string(idx) +
              (idx < 0 ? " is negative" : " out of range (" + std::to_string(vertex_count_) + " vertices)");
          if (ascii) in_.fail_at_line(what);
          in_.fail_at_byte(iat, what);
        }
        cells[item_] = idx;
      }
    }
    item_ = 0;
  }

  void skip_element(const Element& e) {
    if (e.props.empty()) {  // no data, whatever its count: nothing to loop over
      item_ = e.count;
      return;
    }
    if (encoding_ != Encoding::ascii && e.fixed_size()) {
      const std::uint64_t size = std::max<std::size_t>(1, e.min_binary_size());
      if (e.count - item_ > in_.remaining() / size) {  // (a count times a size may overflow)
        item_ += in_.remaining() / size;
        truncated(e);
      }
      const std::uint64_t len = (e.count - item_) * size;
      in_.skip(len, "element");
      item_ = e.count;
      return;
    }
    while (item_ < e.count) {
      for (const auto& p : e.props) skip_property(e, p);
      ++item_;
    }
  }

  void check_trailing() {
    if (trailing_checked_) return;
    trailing_checked_ = true;
    // Whitespace after the last element is tolerated (many writers end with a newline).
    while (!in_.at_end()) {
      std::uint64_t at = in_.offset();
      int c = in_.get();
      if (c == ' ' || c == '\n' || c == '\r' || c == '\t') continue;
      std::string what = "unexpected data after the last element (the header's counts are too small?)";
      if (encoding_ == Encoding::ascii) in_.fail_at_line(what);
      in_.fail_at_byte(at, what);
    }
  }

  InputFile in_;
  Encoding encoding_ = Encoding::ascii;
  bool swap_ = false;
  std::vector<Element> elements_;
  std::uint64_t header_line_ = 0;
  std::uint64_t body_start_ = 0;
  int vertex_element_ = -1, face_element_ = -1, strip_element_ = -1;
  int vx_ = -1, vy_ = -1, vz_ = -1;
  int face_index_prop_ = -1, strip_index_prop_ = -1;
  std::uint64_t vertex_count_ = 0;
  std::size_t element_ = 0;
  std::uint64_t item_ = 0;
  std::vector<std::int64_t> poly_;
  bool trailing_checked_ = false;
  // A range image: its size from the header, its element, and its cells and points
  // (gathered while the file is read, gone once triangulated).
  std::uint64_t grid_cols_ = 0, grid_rows_ = 0;
  int grid_element_ = -1, grid_index_prop_ = -1;
  double grid_max_edge_ = 0;
  bool grid_read_ = false;
  std::optional<detail::RangeGrid> grid_;
};

}  // namespace

namespace detail {
std::unique_ptr<MeshReader> open_ply(const std::string& path, const ReadOptions& options) {
  return std::make_unique<PlyReader>(path, options);
}
}  // namespace detail

}  // namespace metro
