// OpenInventor 2.x ascii reader (and VRML 1.0, its twin), the format the paper's Metro
// read: `Coordinate3 { point [ x y z, ... ] }` and `IndexedFaceSet { coordIndex [ i, j,
// k, -1, ... ] }`. An IndexedFaceSet uses the most recent Coordinate3 in scope
// (Separator restores the scope; DEF/USE of a Coordinate3 work). Other nodes and fields
// are read past. Transform nodes are not applied (docs/formats.md). The point and index
// lists are streamed: neither is ever held whole.

#include <cctype>
#include <map>

#include "metro/io/input_file.h"
#include "metro/io/mesh_reader.h"

namespace metro {
namespace {

struct Coords {
  std::uint64_t base = 0;   // global index of the node's first point
  std::uint64_t count = 0;  // points in the node
  bool valid = false;
};

enum class Kind { other, separator, coordinate3, face_set };

class InventorReader final : public MeshReader {
public:
  explicit InventorReader(const std::string& path) : MeshReader(path, MeshFormat::inventor), in_(path) {
    in_.skip_utf8_bom();
    std::string first;
    if (!in_.read_line(first)) throw parse_error(path, "empty file");
    bool iv = first.rfind("#Inventor V2", 0) == 0, vrml = first.rfind("#VRML V1.0", 0) == 0;
    if (!iv && !vrml) throw parse_error_at_line(path, 1, "not an OpenInventor 2.x file: no \"#Inventor V2\" line");
    if (first.find("binary") != std::string::npos)
      throw parse_error_at_line(path, 1, "binary OpenInventor is not supported (convert it to ascii)");
  }

  std::uint64_t bytes_read() const override { return in_.offset(); }
  std::uint64_t bytes_total() const override { return in_.size(); }

  bool next(MeshChunk& chunk, std::size_t max_items) override {
    begin_chunk(chunk);
    while (chunk.items() < max_items) {
      if (mode_ == Mode::points) {
        if (!read_points(chunk, max_items)) continue;
        break;
      }
      if (mode_ == Mode::indices) {
        if (!read_indices(chunk, max_items)) continue;
        break;
      }
      if (!structure(chunk)) break;
    }
    end_chunk(chunk);
    return chunk.items() > 0;
  }

private:
  enum class Mode { structure, points, indices };

  // ---- lexer: punctuation { } [ ] , are tokens of their own; '#' starts a comment ----
  const std::string& peek() {
    if (!have_peek_) {
      lex(peek_);
      peek_line_ = in_.line();
      have_peek_ = true;
    }
    return peek_;
  }
  std::string take() {
    peek();
    have_peek_ = false;
    line_ = peek_line_;
    return std::move(peek_);
  }
  void lex(std::string& out) {
    out.clear();
    for (;;) {
      if (!in_.skip_blanks(true)) return;
      int c = in_.peek();
      if (c == '#') {
        in_.skip_line();
        continue;
      }
      break;
    }
    int c = in_.get();
    out.push_back(static_cast<char>(c));
    if (c == '{' || c == '}' || c == '[' || c == ']' || c == ',') return;
    if (c == '"') {
      for (;;) {
        int d = in_.get();
        if (d < 0) fail("truncated: unterminated string");
        out.push_back(static_cast<char>(d));
        if (d == '\\') {
          int e = in_.get();
          if (e < 0) fail("truncated: unterminated string");
          out.push_back(static_cast<char>(e));
        } else if (d == '"') {
          return;
        }
      }
    }
    for (;;) {
      int d = in_.peek();
      if (d < 0 || std::isspace(d) || d == '{' || d == '}' || d == '[' || d == ']' || d == ',' || d == '#') return;
      out.push_back(static_cast<char>(in_.get()));
    }
  }
  [[noreturn]] void fail(const std::string& what) const { throw parse_error_at_line(path_, line_, what); }

  static bool is_identifier(const std::string& t) {
    return !t.empty() && (std::isalpha(static_cast<unsigned char>(t[0])) || t[0] == '_');
  }
  static bool is_number(const std::string& t) {
    double v;
    return parse_double(t, v);
  }

  double number(const std::string& t, const char* what) {
    double v;
    if (!parse_double(t, v)) fail(std::string("expected a number for ") + what + ", found \"" + t.substr(0, 40) + "\"");
    return v;
  }

  // Skips one field value: a bracketed list or a run of scalars.
  void skip_value() {
    std::string t = take();
    if (t.empty()) fail("truncated: a field without a value");
    if (t == "[") {
      for (;;) {
        std::string u = take();
        if (u.empty()) fail("truncated: unclosed [");
        if (u == "]") return;
      }
    }
    if (t == "{" || t == "}" || t == "]") fail("unexpected \"" + t + "\"");
    if (is_number(t)) {
      while (is_number(peek()) || peek() == ",") take();
    }
  }

  // Advances the structural parse by one step; false at the end of the file.
  bool structure(MeshChunk& chunk) {
    std::string t = take();
    if (t.empty()) {
      if (!stack_.empty()) fail("truncated: " + std::to_string(stack_.size()) + " unclosed {");
      return false;
    }
    if (t == "}") {
      if (stack_.empty()) fail("unmatched }");
      Frame f = stack_.back();
      stack_.pop_back();
      if (f.kind == Kind::coordinate3) {
        if (!pending_def_.empty()) defs_[pending_def_] = current_;
        pending_def_.clear();
      }
      if (f.kind == Kind::separator) current_ = f.saved;
      return true;
    }
    Kind here = stack_.empty() ? Kind::separator : stack_.back().kind;
    if (t == "DEF") {
      std::string name = take();
      if (!is_identifier(name)) fail("DEF without a name");
      def_name_ = name;
      return true;
    }
    if (t == "USE") {
      std::string name = take();
      auto it = defs_.find(name);
      if (it != defs_.end()) current_ = it->second;
      return true;
    }
    if (!is_identifier(t)) fail("unexpected \"" + t.substr(0, 40) + "\"");
    if (peek() == "{") {
      take();
      Frame f;
      // A Separator restores the traversal state on exit; a Group and the rest do not.
      f.kind = t == "Coordinate3"                                    ? Kind::coordinate3
               : t == "IndexedFaceSet"                               ? Kind::face_set
               : (t == "Separator" || t == "TransformSeparator") ? Kind::separator
                                                                     : Kind::other;
      f.saved = current_;
      if (f.kind == Kind::coordinate3) {
        current_ = Coords{vertices_so_far_, 0, true};
        pending_def_ = def_name_;
      }
      def_name_.clear();
      stack_.push_back(f);
      return true;
    }
    // A field of the enclosing node.
    if (here == Kind::coordinate3 && t == "point") {
      if (peek() == "[") {
        take();
        mode_ = Mode::points;
        axis_ = 0;
      } else {
        Vec3 p{number(take(), "x"), number(take(), "y"), number(take(), "z")};
        emit_point(p, chunk);
      }
      return true;
    }
    if (here == Kind::face_set && t == "coordIndex") {
      if (!current_.valid) fail("an IndexedFaceSet before any Coordinate3");
      poly_.clear();
      if (peek() == "[") {
        take();
        mode_ = Mode::indices;
      } else {
        fail("coordIndex without a [ list ]");
      }
      return true;
    }
    skip_value();
    return true;
  }

  void emit_point(const Vec3& p, MeshChunk& chunk) {
    if (!in_range(p)) fail("a point with " + coordinate_problem(p));
    if (vertices_so_far_ >= 0xffffffffULL) fail("more than 4294967295 vertices");
    chunk.vertices.push_back(p);
    ++vertices_so_far_;
    ++current_.count;
  }

  // Returns true when the chunk is full (list not finished), false when the list ended.
  bool read_points(MeshChunk& chunk, std::size_t max_items) {
    while (chunk.items() < max_items) {
      std::string t = take();
      if (t.empty()) fail("truncated: the file ends inside a point list");
      if (t == ",") {
        if (axis_ != 0) fail("a point with fewer than 3 coordinates");
        continue;
      }
      if (t == "]") {
        if (axis_ != 0) fail("a point with fewer than 3 coordinates");
        mode_ = Mode::structure;
        return false;
      }
      xyz_[axis_++] = number(t, "a point coordinate");
      if (axis_ == 3) {
        axis_ = 0;
        emit_point({xyz_[0], xyz_[1], xyz_[2]}, chunk);
      }
    }
    return true;
  }

  bool read_indices(MeshChunk& chunk, std::size_t max_items) {
    while (chunk.items() < max_items) {
      std::string t = take();
      if (t.empty()) fail("truncated: the file ends inside a coordIndex list");
      if (t == ",") continue;
      if (t == "]") {
        end_polygon(chunk);
        mode_ = Mode::structure;
        return false;
      }
      std::int64_t i;
      if (!parse_int64(t, i)) fail("expected a vertex index, found \"" + t.substr(0, 40) + "\"");
      if (i == -1) {
        end_polygon(chunk);
        continue;
      }
      if (i < 0 || static_cast<std::uint64_t>(i) >= current_.count)
        fail("vertex index " + std::to_string(i) + (i < 0 ? " is negative" : " out of range (" +
                                                                             std::to_string(current_.count) + " points)"));
      poly_.push_back(static_cast<std::uint32_t>(current_.base + static_cast<std::uint64_t>(i)));
    }
    return true;
  }

  void end_polygon(MeshChunk& chunk) {
    if (poly_.empty()) return;
    if (poly_.size() < 3) fail("a polygon with " + std::to_string(poly_.size()) + " vertices (at least 3 needed)");
    for (std::size_t k = 1; k + 1 < poly_.size(); ++k) chunk.faces.push_back({poly_[0], poly_[k], poly_[k + 1]});
    poly_.clear();
  }

  struct Frame {
    Kind kind = Kind::other;
    Coords saved;
  };

  InputFile in_;
  std::string peek_;
  bool have_peek_ = false;
  std::uint64_t peek_line_ = 1, line_ = 1;
  std::vector<Frame> stack_;
  Coords current_;
  std::map<std::string, Coords> defs_;
  std::string def_name_, pending_def_;
  Mode mode_ = Mode::structure;
  int axis_ = 0;
  double xyz_[3] = {0, 0, 0};
  std::vector<std::uint32_t> poly_;
  std::uint64_t vertices_so_far_ = 0;
};

}  // namespace

namespace detail {
std::unique_ptr<MeshReader> open_inventor(const std::string& path) { return std::make_unique<InventorReader>(path); }
}  // namespace detail

}  // namespace metro
