#include "answers/texture.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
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
struct PlyFaceRec {
  std::uint32_t v[3];
  float uv[6];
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

// Shelf packing in face order, written to PNG pages shelf by shelf.
class Atlas {
public:
  Atlas(std::string stem, ColorMode mode, double top) : stem_(std::move(stem)), mode_(mode), top_(top) {}

  int pages() const { return page_ + 1; }
  std::string page_name(int p) const { return base_name(stem_) + "_" + std::to_string(p) + ".png"; }

  struct Placement {
    int page, x, y;
  };
  // Places a block of w x h interior texels (plus a one-texel gutter).
  Placement place(Block&& b) {
    const int W = b.w + 2, H = b.h + 2;
    if (x_ + W > kPage) next_shelf();
    if (y_ + H > kPage) next_page();
    if (!png_) open_page();
    b.x = x_;
    b.y = y_;
    x_ += W;
    shelf_h_ = std::max(shelf_h_, H);
    const Placement at{page_, b.x, b.y};
    shelf_.push_back(std::move(b));
    return at;
  }
  void finish() {
    next_shelf();
    if (png_) {
      std::vector<std::uint8_t> black(3 * kPage, 0);
      while (png_->rows_written() < static_cast<std::uint32_t>(kPage)) png_->row(black.data());
      png_->close();
      png_.reset();
    }
  }

private:
  std::array<std::uint8_t, 3> color(float e) const {
    return mode_ == ColorMode::signed_texture ? signed_error_color(e, top_) : error_color(std::fabs(e), top_);
  }

  void open_page() { png_ = std::make_unique<PngWriter>(dir_of(stem_) + page_name(page_), kPage, kPage); }
  static std::string dir_of(const std::string& p) {
    auto s = p.find_last_of('/');
    return s == std::string::npos ? "" : p.substr(0, s + 1);
  }

  void next_page() {
    next_shelf();
    if (png_) {
      std::vector<std::uint8_t> black(3 * kPage, 0);
      while (png_->rows_written() < static_cast<std::uint32_t>(kPage)) png_->row(black.data());
      png_->close();
      png_.reset();
    }
    ++page_;
    x_ = y_ = 0;
  }

  // Rasterises the shelf's blocks into a band of rows and writes it.
  void next_shelf() {
    if (shelf_.empty()) {
      x_ = 0;
      return;
    }
    std::vector<std::uint8_t> band(static_cast<std::size_t>(3) * kPage * shelf_h_, 0);
    for (const Block& b : shelf_) paint(b, band);
    for (int r = 0; r < shelf_h_; ++r) png_->row(band.data() + static_cast<std::size_t>(3) * kPage * r);
    shelf_.clear();
    y_ += shelf_h_;
    x_ = 0;
    shelf_h_ = 0;
  }

  void paint(const Block& b, std::vector<std::uint8_t>& band) const {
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
        std::uint8_t* px = &band[3 * (static_cast<std::size_t>(j + b.y - y_) * kPage + static_cast<std::size_t>(b.x + i))];
        std::copy(tex[at(i, j)].begin(), tex[at(i, j)].end(), px);
      }
  }

  std::string stem_;
  ColorMode mode_;
  double top_;
  int page_ = 0, x_ = 0, y_ = 0, shelf_h_ = 0;
  std::vector<Block> shelf_;
  std::unique_ptr<PngWriter> png_;
};

std::string fmt(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.9g", v);
  return b;
}

// Every sample of the side into `texels`, sorted face by face in raster order.
void sort_texels(const RunFile& run, Side side, ExternalSorter<TexelRec>& texels, const Control& ctl) {
  const std::uint64_t n = run.samples(side);
  SampleColumns b;
  ctl.begin("texture: reading samples", n, "samples");
  for_each_row_block(n, [&](std::uint64_t first, std::size_t k) {
    run.read_samples(side, first, k, b, Column::distance | Column::face | Column::raster);
    for (std::size_t i = 0; i < k; ++i)
      texels.push({static_cast<std::uint32_t>(b.face[i]), b.raster[2 * i + 1], b.raster[2 * i], static_cast<float>(b.distance[i])});
    ctl.update(first + k);
    ctl.check();
  });
  ctl.end();
  texels.finish();
}

// Face f (corners t) placed in the atlas with its texels (the next ones of the sorted
// `texels`: `next`, while `have`): its page, and its corners' texture coordinates in uv.
int place_face(Atlas& atlas, ExternalSorter<TexelRec>& texels, TexelRec& next, bool& have, std::uint32_t f,
               const Triangle& t, double h, float uv[6]) {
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
    uv[2 * k] = static_cast<float>(X / kPage);
    uv[2 * k + 1] = static_cast<float>(1.0 - Y / kPage);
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

  // The vertices, as the pivot has them.
  std::unique_ptr<TextOut> objfile;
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
  if (obj) {
    objfile = std::make_unique<TextOut>(o.out);
    objfile->put("# metro error texture (" + std::string(o.mode == ColorMode::signed_texture ? "signed" : "unsigned") +
                 "), colour top " + fmt(top) + "\nmtllib " + base_name(stem) + ".mtl\n");
    write_vertices([&](const Vec3& p) { objfile->put("v " + fmt(p.x) + " " + fmt(p.y) + " " + fmt(p.z) + "\n"); });
  }
  RecordWriter<PlyFaceRec> ply_faces;
  if (!obj) ply_faces.open(tmp.file("faces"), std::size_t(1) << 20);

  Atlas atlas(stem, o.mode, top);
  TexelRec next{};
  bool have = texels.next(next);
  int current_page = -1;
  std::uint64_t faces = 0;
  ctl.begin("texture: atlas", stats.faces, "faces");
  stream_faces(mesh, static_cast<std::size_t>(o.memory / 2), tmp, ctl, [&](std::uint32_t f, const Face& v, const Triangle& t) {
    if (f >= stats.faces) throw MismatchError(mesh + ": more faces than the run sampled: not the run's pivot");
    ++faces;
    float uv[6];
    const int page = place_face(atlas, texels, next, have, f, t, h, uv);
    if (obj) {
      std::string s;
      for (int k = 0; k < 3; ++k) s += "vt " + fmt(uv[2 * k]) + " " + fmt(uv[2 * k + 1]) + "\n";
      if (page != current_page) {
        s += "usemtl page_" + std::to_string(page) + "\n";
        current_page = page;
      }
      const std::uint64_t t0 = 3 * static_cast<std::uint64_t>(f) + 1;
      s += "f " + std::to_string(v[0] + 1) + "/" + std::to_string(t0) + " " + std::to_string(v[1] + 1) + "/" +
           std::to_string(t0 + 1) + " " + std::to_string(v[2] + 1) + "/" + std::to_string(t0 + 2) + "\n";
      objfile->put(s);
    } else {
      PlyFaceRec r;
      std::copy(v.begin(), v.end(), r.v);
      std::copy(uv, uv + 6, r.uv);
      r.page = page;
      ply_faces.push(r);
    }
    if ((f & 0xfff) == 0) ctl.update(f);
  });
  atlas.finish();
  ctl.end();
  if (faces != stats.faces) throw MismatchError(mesh + ": fewer faces than the run sampled: not the run's pivot");

  if (obj) {
    TextOut mtl(stem + ".mtl");
    for (int p = 0; p < atlas.pages(); ++p)
      mtl.put("newmtl page_" + std::to_string(p) + "\nKa 1 1 1\nKd 1 1 1\nKs 0 0 0\nillum 1\nmap_Kd " + atlas.page_name(p) + "\n");
    mtl.close();
    objfile->close();
    return;
  }
  ply_faces.close();
  PlyLayout layout;
  layout.double_coords = !stats.float_coordinates;
  layout.texcoords = true;
  layout.texnumber = atlas.pages() > 1;
  for (int p = 0; p < atlas.pages(); ++p) layout.comments.push_back("TextureFile " + atlas.page_name(p));
  const bool soup = open_mesh(mesh)->soup();
  PlyWriter out(o.out, layout, soup ? 3 * stats.faces : stats.vertices, stats.faces);
  write_vertices([&](const Vec3& p) { out.vertex(p); });
  RecordReader<PlyFaceRec> fr(tmp.file("faces"), std::size_t(1) << 20);
  PlyFaceRec r;
  while (fr.next(r)) out.face(r.v, r.uv, r.page);
  out.close();
}

}  // namespace metro::detail
