#include "answers/texture.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <optional>

#include "metro/core/error.h"
#include "metro/ingest/external_sort.h"
#include "metro/ingest/ingest.h"
#include "metro/io/mesh_reader.h"
#include "metro/ingest/record_file.h"
#include "metro/sampling/sample_faces.h"
#include "io/png_writer.h"
#include "io/ply_writer.h"

namespace metro::detail {

namespace {

#pragma pack(push, 1)
struct TexelRec {  // one sample at its texel
  std::uint32_t face;
  std::int32_t j, i;
  float error;  // signed
  bool operator<(const TexelRec& o) const {
    if (face != o.face) return face < o.face;
    if (j != o.j) return j < o.j;
    return i < o.i;
  }
};
struct FaceRec {  // a face's corners, their texel coordinates (x, y, down) and page
  std::uint32_t v[3];
  double xy[6];
  std::int32_t page;
};
#pragma pack(pop)

std::string stem_of(const std::string& path) {
  auto dot = path.find_last_of('.'), slash = path.find_last_of('/');
  return dot == std::string::npos || (slash != std::string::npos && dot < slash) ? path : path.substr(0, dot);
}

// A buffered text writer that replaces its file atomically on close().
class TextOut {
public:
  explicit TextOut(const std::string& path) : path_(path), part_(path + ".part"), fd_(open_for_write(part_, true)) {}
  ~TextOut() {
    if (fd_ >= 0) {
      ::close(fd_);
      remove_tree(part_);
    }
  }
  void put(const std::string& s) {
    buf_ += s;
    if (buf_.size() > (std::size_t(1) << 20)) flush();
  }
  void close() {
    flush();
    int fd = fd_;
    fd_ = -1;
    close_fd(fd, part_);
    rename_file(part_, path_);
  }

private:
  void flush() {
    write_all(fd_, buf_.data(), buf_.size(), part_);
    buf_.clear();
  }
  std::string path_, part_;
  int fd_;
  std::string buf_;
};

struct Block {
  int x = 0, y = 0;  // top-left texel of the block, gutter included, in the page
  int w = 0, h = 0;  // interior size
  int k = 1;         // downsampling factor: texel (i, j) holds sample (k i.., k j..)
  std::vector<TexelRec> samples;
};

// Skyline packing in face order (bottom-left: each block where its top is lowest, then
// leftmost, over the profile that the blocks placed so far leave), into a page held in
// memory (3 x kPage x kPage bytes: what the texture needs whatever the mesh), written
// when the next block does not fit, cropped to what its blocks cover.
class Atlas {
public:
  Atlas(std::string stem, ColorMode mode, double top) : stem_(std::move(stem)), mode_(mode), top_(top) {}

  int pages() const { return static_cast<int>(sizes_.size()); }
  std::string page_name(int p) const { return base_name(stem_) + "_" + std::to_string(p) + ".png"; }
  // Page p's size in texels, once written.
  std::pair<int, int> size(int p) const { return sizes_[static_cast<std::size_t>(p)]; }

  struct Placement {
    int page, x, y;
  };
  // Places and paints a block of w x h interior texels (plus a one-texel gutter).
  Placement place(Block&& b) {
    const int W = b.w + 2, H = b.h + 2;
    int x = 0, y = 0;
    if (page_.empty() || !fit(W, H, x, y)) {
      write_page();
      page_.assign(static_cast<std::size_t>(3) * kPage * kPage, 0);
      sky_.assign(1, Segment{0, kPage, 0});
      used_w_ = used_h_ = 0;
      fit(W, H, x, y);  // (an empty page holds any block)
    }
    raise(x, W, y + H);
    b.x = x;
    b.y = y;
    used_w_ = std::max(used_w_, x + W);
    used_h_ = std::max(used_h_, y + H);
    paint(b);
    return {static_cast<int>(sizes_.size()), x, y};
  }
  void finish() { write_page(); }

private:
  struct Segment {  // the profile over [x, x + w): its lowest free row
    int x, w, y;
  };

  // The lowest, then leftmost, position of a W x H block on the profile.
  bool fit(int W, int H, int& bx, int& by) const {
    bool found = false;
    for (std::size_t i = 0; i < sky_.size(); ++i) {
      const int x = sky_[i].x;
      if (x + W > kPage) break;
      int y = 0;
      for (std::size_t j = i; j < sky_.size() && sky_[j].x < x + W; ++j) y = std::max(y, sky_[j].y);
      if (y + H <= kPage && (!found || y < by)) {
        found = true;
        bx = x;
        by = y;
      }
    }
    return found;
  }
  // The profile over [x, x + W) becomes `top` (the segments stay in order, covering the
  // page's width; neighbours at one height merge).
  void raise(int x, int W, int top) {
    std::vector<Segment> out;
    bool placed = false;
    for (const Segment& s : sky_) {
      const int end = s.x + s.w;
      if (end <= x || s.x >= x + W) {
        if (s.x >= x + W && !placed) out.push_back({x, W, top}), placed = true;
        out.push_back(s);
        continue;
      }
      if (s.x < x) out.push_back({s.x, x - s.x, s.y});
      if (!placed) out.push_back({x, W, top}), placed = true;
      if (end > x + W) out.push_back({x + W, end - (x + W), s.y});
    }
    if (!placed) out.push_back({x, W, top});
    sky_.clear();
    for (const Segment& s : out) {
      if (!sky_.empty() && sky_.back().y == s.y) sky_.back().w += s.w;
      else sky_.push_back(s);
    }
  }

  std::array<std::uint8_t, 3> color(float e) const {
    return mode_ == ColorMode::signed_texture ? signed_error_color(e, top_) : error_color(std::fabs(e), top_);
  }

  static std::string dir_of(const std::string& p) {
    auto s = p.find_last_of('/');
    return s == std::string::npos ? "" : p.substr(0, s + 1);
  }

  // The page in memory, cropped to its blocks.
  void write_page() {
    if (page_.empty()) return;
    const int w = std::max(1, used_w_), h = std::max(1, used_h_);
    PngWriter png(dir_of(stem_) + page_name(static_cast<int>(sizes_.size())), static_cast<std::uint32_t>(w),
                  static_cast<std::uint32_t>(h));
    for (int r = 0; r < h; ++r) png.row(page_.data() + static_cast<std::size_t>(3) * kPage * r);
    png.close();
    sizes_.push_back({w, h});
    page_.clear();
  }

  void paint(const Block& b) {
    const int W = b.w + 2, H = b.h + 2;
    std::vector<std::array<std::uint8_t, 3>> tex(static_cast<std::size_t>(W) * H);
    std::vector<char> have(static_cast<std::size_t>(W) * H, 0);
    auto at = [&](int i, int j) { return static_cast<std::size_t>(j) * W + i; };
    for (const TexelRec& s : b.samples) {
      int i = std::clamp(s.i / b.k, 0, b.w - 1) + 1, j = std::clamp(s.j / b.k, 0, b.h - 1) + 1;
      tex[at(i, j)] = color(s.error);
      have[at(i, j)] = 1;
    }
    if (b.samples.empty()) {
      std::fill(tex.begin(), tex.end(), std::array<std::uint8_t, 3>{128, 128, 128});
    } else {
      // Texels without a sample (outside the triangle, beside its edges) take the nearest
      // sampled one along the row, then rows without any take the nearest row: bilinear
      // filtering then never mixes in a neighbour's colours. The gutter repeats the edges.
      std::vector<char> row_has(static_cast<std::size_t>(H), 0);
      for (int j = 1; j <= b.h; ++j) {
        int last = -1;
        for (int i = 1; i <= b.w; ++i) {
          if (have[at(i, j)]) {
            if (last < 0)
              for (int m = 1; m < i; ++m) tex[at(m, j)] = tex[at(i, j)];
            else
              for (int m = last + 1; m < i; ++m) tex[at(m, j)] = (m - last <= i - m) ? tex[at(last, j)] : tex[at(i, j)];
            last = i;
          }
        }
        if (last >= 0) {
          for (int m = last + 1; m <= b.w; ++m) tex[at(m, j)] = tex[at(last, j)];
          row_has[j] = 1;
        }
      }
      for (int j = 1; j <= b.h; ++j) {
        if (row_has[j]) continue;
        int d = 1;
        for (;; ++d) {
          if (j - d >= 1 && row_has[j - d]) {
            for (int i = 1; i <= b.w; ++i) tex[at(i, j)] = tex[at(i, j - d)];
            break;
          }
          if (j + d <= b.h && row_has[j + d]) {
            for (int i = 1; i <= b.w; ++i) tex[at(i, j)] = tex[at(i, j + d)];
            break;
          }
        }
      }
      for (int j = 1; j <= b.h; ++j) {
        tex[at(0, j)] = tex[at(1, j)];
        tex[at(W - 1, j)] = tex[at(W - 2, j)];
      }
      for (int i = 0; i < W; ++i) {
        tex[at(i, 0)] = tex[at(i, 1)];
        tex[at(i, H - 1)] = tex[at(i, H - 2)];
      }
    }
    // Texel row j is image row y + j: v grows downwards in the image, upwards in UVs.
    for (int j = 0; j < H; ++j)
      for (int i = 0; i < W; ++i) {
        std::uint8_t* px = &page_[3 * (static_cast<std::size_t>(j + b.y) * kPage + static_cast<std::size_t>(b.x + i))];
        std::copy(tex[at(i, j)].begin(), tex[at(i, j)].end(), px);
      }
  }

  std::string stem_;
  ColorMode mode_;
  double top_;
  std::vector<std::uint8_t> page_;  // RGB, kPage x kPage; empty between pages
  std::vector<Segment> sky_;
  int used_w_ = 0, used_h_ = 0;
  std::vector<std::pair<int, int>> sizes_;  // of the pages written
};

std::string fmt(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.9g", v);
  return b;
}

// Every sample of the figures (none counted apart: their texels stay the background) of
// the side into `texels`, sorted face by face in raster order.
void sort_texels(const RunFile& run, Side side, ExternalSorter<TexelRec>& texels, const Control& ctl) {
  const std::uint64_t n = run.samples(side);
  SampleColumns b;
  ctl.begin("texture: reading samples", n, "samples");
  for_each_row_block(n, [&](std::uint64_t first, std::size_t k) {
    run.read_samples(side, first, k, b, Column::distance | Column::face | Column::raster | Column::flag);
    const std::size_t kept = keep_included(b, k, 0);
    for (std::size_t i = 0; i < kept; ++i)
      texels.push({static_cast<std::uint32_t>(b.face[i]), b.raster[2 * i + 1], b.raster[2 * i], static_cast<float>(b.distance[i])});
    ctl.update(first + k);
    ctl.check();
  });
  ctl.end();
  texels.finish();
}

// Face f (corners t) placed in the atlas with its texels (the next ones of the sorted
// `texels`: `next`, while `have`): its page, and its corners' texel coordinates in xy
// (normalised once the page's size is known).
int place_face(Atlas& atlas, ExternalSorter<TexelRec>& texels, TexelRec& next, bool& have, std::uint32_t f,
               const Triangle& t, double h, double xy[6]) {
  Block b;
  while (have && next.face < f) have = texels.next(next);
  while (have && next.face == f) {
    b.samples.push_back(next);
    have = texels.next(next);
  }
  const FaceFrame fr = face_frame(t);
  std::int32_t w = 1, hh = 1;
  if (fr.valid) raster_size(fr, h, w, hh);
  b.k = std::max(1, static_cast<int>(std::ceil(std::max(double(w) / (kPage - 2), double(hh) / kMaxBlock))));
  b.w = std::max(1, (w + b.k - 1) / b.k);
  b.h = std::max(1, (hh + b.k - 1) / b.k);
  const int bw = b.w, bh = b.h, bk = b.k;
  const Atlas::Placement placed = atlas.place(std::move(b));
  const int page = placed.page;
  for (int k = 0; k < 3; ++k) {
    double X, Y;
    if (fr.valid) {
      X = placed.x + 1 + dot(t[k] - fr.o, fr.U) / (h * bk);
      Y = placed.y + 1 + dot(t[k] - fr.o, fr.V) / (h * bk);
    } else {
      X = placed.x + 1 + 0.5 * bw;
      Y = placed.y + 1 + 0.5 * bh;
    }
    xy[2 * k] = X;
    xy[2 * k + 1] = Y;
  }
  return page;
}

}  // namespace

void write_texture(const RunFile& run, const RunSummary& sum, const ColorizeOptions& o, const std::string& mesh,
                   double top, const Control& ctl) {
  const Side side = o.side;
  const double h = sum.h[side_index(side)];
  const MeshStats& stats = side == Side::forward ? sum.a : sum.b;
  const bool obj = o.out.size() > 4 && (o.out.compare(o.out.size() - 4, 4, ".obj") == 0 || o.out.compare(o.out.size() - 4, 4, ".OBJ") == 0);
  const std::string stem = stem_of(o.out);
  TempDir tmp(o.tmp_dir, "metro-texture");

  // The samples, face by face in raster order.
  ExternalSorter<TexelRec> texels(static_cast<std::size_t>(o.memory / 3), tmp, "texels");
  sort_texels(run, side, texels, ctl);

  // The faces placed, in face order, with their texel coordinates.
  RecordWriter<FaceRec> placed(tmp.file("faces"), std::size_t(1) << 20);
  Atlas atlas(stem, o.mode, top);
  TexelRec next{};
  bool have = texels.next(next);
  std::uint64_t faces = 0;
  ctl.begin("texture: atlas", stats.faces, "faces");
  stream_faces(mesh, static_cast<std::size_t>(o.memory / 2), tmp, ctl, [&](std::uint32_t f, const Face& v, const Triangle& t) {
    check_pivot_faces(mesh, std::uint64_t(f) + 1, stats.faces, false);
    ++faces;
    FaceRec r;
    std::memcpy(r.v, v.data(), sizeof r.v);
    double xy[6];  // (a packed record's fields are not aligned: copied in)
    r.page = place_face(atlas, texels, next, have, f, t, h, xy);
    std::memcpy(r.xy, xy, sizeof xy);
    placed.push(r);
    if ((f & 0xfff) == 0) ctl.update(f);
  });
  atlas.finish();
  placed.close();
  ctl.end();
  check_pivot_faces(mesh, faces, stats.faces, true);
  // A corner's UV: its texel coordinates over its page's size, v up.
  auto uv_of = [&](const FaceRec& r, float uv[6]) {
    const auto [w, hgt] = atlas.size(r.page);
    double xy[6];
    std::memcpy(xy, r.xy, sizeof xy);
    for (int k = 0; k < 3; ++k) {
      uv[2 * k] = static_cast<float>(xy[2 * k] / w);
      uv[2 * k + 1] = static_cast<float>(1.0 - xy[2 * k + 1] / hgt);
    }
  };

  // The vertices, as the pivot has them.
  auto write_vertices = [&](auto&& emit) {
    auto reader = open_mesh(mesh);
    MeshChunk c;
    while (reader->next(c, kReadChunk)) {
      for (const Vec3& p : c.vertices) emit(p);
      for (const Triangle& t : c.soup)
        for (const Vec3& p : t) emit(p);
      ctl.check();
    }
  };
  RecordReader<FaceRec> fr(tmp.file("faces"), std::size_t(1) << 20);
  FaceRec r;
  float uv[6];
  if (obj) {
    TextOut objfile(o.out);
    objfile.put("# metro error texture (" + std::string(o.mode == ColorMode::signed_texture ? "signed" : "unsigned") +
                "), colour top " + fmt(top) + "\nmtllib " + base_name(stem) + ".mtl\n");
    write_vertices([&](const Vec3& p) { objfile.put("v " + fmt(p.x) + " " + fmt(p.y) + " " + fmt(p.z) + "\n"); });
    int current_page = -1;
    for (std::uint64_t f = 0; fr.next(r); ++f) {
      uv_of(r, uv);
      std::string line;
      for (int k = 0; k < 3; ++k) line += "vt " + fmt(uv[2 * k]) + " " + fmt(uv[2 * k + 1]) + "\n";
      if (r.page != current_page) {
        line += "usemtl page_" + std::to_string(r.page) + "\n";
        current_page = r.page;
      }
      const std::uint64_t t0 = 3 * f + 1;
      line += "f " + std::to_string(r.v[0] + 1) + "/" + std::to_string(t0) + " " + std::to_string(r.v[1] + 1) + "/" +
              std::to_string(t0 + 1) + " " + std::to_string(r.v[2] + 1) + "/" + std::to_string(t0 + 2) + "\n";
      objfile.put(line);
    }
    TextOut mtl(stem + ".mtl");
    for (int p = 0; p < atlas.pages(); ++p)
      mtl.put("newmtl page_" + std::to_string(p) + "\nKa 1 1 1\nKd 1 1 1\nKs 0 0 0\nillum 1\nmap_Kd " + atlas.page_name(p) + "\n");
    mtl.close();
    objfile.close();
    return;
  }
  PlyLayout layout;
  layout.double_coords = !stats.float_coordinates;
  layout.texcoords = true;
  layout.texnumber = atlas.pages() > 1;
  for (int p = 0; p < atlas.pages(); ++p) layout.comments.push_back("TextureFile " + atlas.page_name(p));
  const bool soup = open_mesh(mesh)->soup();
  PlyWriter out(o.out, layout, soup ? 3 * stats.faces : stats.vertices, stats.faces);
  write_vertices([&](const Vec3& p) { out.vertex(p); });
  while (fr.next(r)) {
    uv_of(r, uv);
    std::uint32_t corners[3];
    std::memcpy(corners, r.v, sizeof corners);
    out.face(corners, uv, r.page);
  }
  out.close();
}

}  // namespace metro::detail
