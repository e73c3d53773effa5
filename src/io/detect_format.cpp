// Format recognition by content (the extension only breaks ties), open_mesh and the
// in-memory read_mesh convenience.

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <unordered_map>

#include "metro/core/temp_dir.h"
#include "metro/io/input_file.h"
#include "metro/io/mesh_reader.h"

namespace metro {

const char* format_name(MeshFormat f) {
  switch (f) {
    case MeshFormat::ply_ascii: return "PLY ascii";
    case MeshFormat::ply_binary_little_endian: return "PLY binary little-endian";
    case MeshFormat::ply_binary_big_endian: return "PLY binary big-endian";
    case MeshFormat::off: return "OFF";
    case MeshFormat::obj: return "OBJ";
    case MeshFormat::stl_ascii: return "STL ascii";
    case MeshFormat::stl_binary: return "STL binary";
    case MeshFormat::inventor: return "OpenInventor ascii";
    case MeshFormat::raw_text: return "raw text";
    case MeshFormat::raw_binary: return "raw binary";
  }
  return "?";
}

namespace {

std::string lower_extension(const std::string& path) {
  std::size_t dot = path.find_last_of('.');
  std::size_t slash = path.find_last_of('/');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return "";
  std::string e = path.substr(dot + 1);
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return e;
}

bool starts_with(const std::string& s, const char* p) { return s.rfind(p, 0) == 0; }

// The first token of the first line that is neither blank nor a '#' comment, and that
// line's tokens.
std::vector<std::string> first_data_line(const std::string& head) {
  std::size_t i = 0;
  while (i < head.size()) {
    std::size_t e = head.find('\n', i);
    if (e == std::string::npos) e = head.size();
    std::string line = head.substr(i, e - i);
    i = e + 1;
    std::size_t c = line.find('#');
    if (c != std::string::npos) line.resize(c);
    std::vector<std::string> tok;
    std::size_t k = 0;
    while (k < line.size()) {
      while (k < line.size() && std::isspace(static_cast<unsigned char>(line[k]))) ++k;
      std::size_t j = k;
      while (j < line.size() && !std::isspace(static_cast<unsigned char>(line[j]))) ++j;
      if (j > k) tok.push_back(line.substr(k, j - k));
      k = j;
    }
    if (!tok.empty()) return tok;
  }
  return {};
}

bool is_off_keyword(const std::string& t) {
  if (t.size() < 3 || t.compare(t.size() - 3, 3, "OFF") != 0) return false;
  return std::all_of(t.begin(), t.end() - 3, [](char c) { return std::strchr("STCN4n", c) != nullptr; });
}

bool is_text(const std::string& head) {
  return std::all_of(head.begin(), head.end(), [](char c) {
    auto u = static_cast<unsigned char>(c);
    return u >= 32 || u == '\n' || u == '\r' || u == '\t' || u == '\f' || u == '\v';
  });
}

// "ply" alone on the first line, blanks after it allowed (some writers leave one).
bool is_ply_magic(const std::string& head) {
  if (!starts_with(head, "ply")) return false;
  std::size_t i = 3;
  while (i < head.size() && (head[i] == ' ' || head[i] == '\t')) ++i;
  return starts_with(head.substr(i), "\n") || starts_with(head.substr(i), "\r\n");
}

}  // namespace

MeshFormat detect_format(const std::string& path) {
  struct stat st {};
  const int fd = open_regular_file(path, st);
  std::string head(4096, '\0');
  ssize_t got = ::pread(fd, head.data(), head.size(), 0);
  std::uint32_t stl_count = 0;
  bool have_count = st.st_size >= 84 && ::pread(fd, &stl_count, 4, 80) == 4;
  ::close(fd);
  if (got < 0) throw parse_error(path, std::string("cannot read: ") + std::strerror(errno));
  head.resize(static_cast<std::size_t>(got));
  if (head.empty()) throw parse_error(path, "empty file");

  const auto size = static_cast<std::uint64_t>(st.st_size);
  // A UTF-8 byte order mark before a text format is read past (docs/formats.md).
  const bool bom = starts_with(head, "\xEF\xBB\xBF");
  if (bom) head.erase(0, 3);
  if (is_ply_magic(head)) {
    if (head.find("\nformat binary_little_endian") != std::string::npos) return MeshFormat::ply_binary_little_endian;
    if (head.find("\nformat binary_big_endian") != std::string::npos) return MeshFormat::ply_binary_big_endian;
    return MeshFormat::ply_ascii;  // or a malformed header, which the reader reports
  }
  if (starts_with(head, "METRORAW")) return MeshFormat::raw_binary;
  if (starts_with(head, "#Inventor V2") || starts_with(head, "#VRML V1.0")) return MeshFormat::inventor;
  // Binary STL is recognised by its size (many binary files begin with "solid" too).
  if (!bom && have_count && 84 + 50 * static_cast<std::uint64_t>(stl_count) == size) return MeshFormat::stl_binary;
  std::size_t lead = head.find_first_not_of(" \t\r\n");
  // Keywords in any case: some writers give SOLID, FACET, VERTEX.
  auto solid_at = [&](std::size_t at) {
    if (at + 5 > head.size()) return false;
    for (std::size_t k = 0; k < 5; ++k)
      if (std::tolower(static_cast<unsigned char>(head[at + k])) != "solid"[k]) return false;
    return true;
  };
  if (lead != std::string::npos && solid_at(lead) && is_text(head)) return MeshFormat::stl_ascii;

  const std::string ext = lower_extension(path);
  if (is_text(head)) {
    auto tok = first_data_line(head);
    if (!tok.empty()) {
      const std::string& k = tok[0];
      if (is_off_keyword(k)) return MeshFormat::off;
      static const char* const obj_keys[] = {"v", "vt", "vn", "vp", "f", "o", "g", "s", "mtllib", "usemtl", "l", "p"};
      if (std::any_of(std::begin(obj_keys), std::end(obj_keys), [&](const char* o) { return k == o; }))
        return MeshFormat::obj;
      std::uint64_t a, b;
      if (tok.size() == 2 && parse_uint64(tok[0], a) && parse_uint64(tok[1], b)) return MeshFormat::raw_text;
    } else {
      // Only comments and blank lines: the extension decides what empty mesh this is.
      if (ext == "obj") return MeshFormat::obj;
      if (ext == "off") return MeshFormat::off;
    }
  }
  // Content is inconclusive: take the extension's word, so its reader can say what is
  // wrong (a binary STL whose size does not match its facet count, say).
  if (ext == "stl") return MeshFormat::stl_binary;
  if (ext == "ply") return MeshFormat::ply_ascii;
  throw parse_error(path, "unrecognised format (not PLY, OFF, OBJ, STL, OpenInventor 2.x or raw)");
}

namespace {
ReadOptions g_read_options;
}  // namespace

void set_read_options(const ReadOptions& o) { g_read_options = o; }

std::unique_ptr<MeshReader> open_format(const std::string& path) {
  switch (detect_format(path)) {
    case MeshFormat::ply_ascii:
    case MeshFormat::ply_binary_little_endian:
    case MeshFormat::ply_binary_big_endian: return detail::open_ply(path, g_read_options);
    case MeshFormat::off: return detail::open_off(path);
    case MeshFormat::obj: return detail::open_obj(path);
    case MeshFormat::stl_ascii: return detail::open_stl(path, false);
    case MeshFormat::stl_binary: return detail::open_stl(path, true);
    case MeshFormat::inventor: return detail::open_inventor(path);
    case MeshFormat::raw_text: return detail::open_raw(path, false);
    case MeshFormat::raw_binary: return detail::open_raw(path, true);
  }
  throw parse_error(path, "unrecognised format");
}

std::unique_ptr<MeshReader> open_mesh(const std::string& path) {
  std::unique_ptr<MeshReader> r = open_format(path);
  if (const Transform* t = g_read_options.transform_of(absolute_path(path)))
    return detail::transformed(std::move(r), *t);
  return r;
}

namespace {
struct Vec3Hash {
  std::size_t operator()(const Vec3& v) const {
    auto bits = [](double d) {
      std::uint64_t u;
      d = d == 0.0 ? 0.0 : d;  // -0 and +0 weld
      std::memcpy(&u, &d, 8);
      return u;
    };
    std::uint64_t h = bits(v.x) * 0x9E3779B97F4A7C15ull;
    h ^= bits(v.y) + 0x7F4A7C159E3779B9ull + (h << 6) + (h >> 2);
    h ^= bits(v.z) + 0x94D049BB133111EBull + (h << 6) + (h >> 2);
    return static_cast<std::size_t>(h);
  }
};
}  // namespace

IndexedMesh read_mesh(const std::string& path) {
  auto reader = open_mesh(path);
  IndexedMesh m;
  MeshChunk chunk;
  std::unordered_map<Vec3, std::uint32_t, Vec3Hash> weld;
  while (reader->next(chunk, kReadChunk)) {
    m.vertices.insert(m.vertices.end(), chunk.vertices.begin(), chunk.vertices.end());
    m.faces.insert(m.faces.end(), chunk.faces.begin(), chunk.faces.end());
    for (const Triangle& t : chunk.soup) {
      Face f;
      for (int k = 0; k < 3; ++k) {
        auto [it, fresh] = weld.emplace(t[k], static_cast<std::uint32_t>(m.vertices.size()));
        if (fresh) m.vertices.push_back(t[k]);
        f[k] = it->second;
      }
      m.faces.push_back(f);
    }
  }
  return m;
}

}  // namespace metro
