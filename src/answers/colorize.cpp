#include "metro/answers/colorize.h"
#include "metro/core/paths.h"

#include <sys/stat.h>

#include <algorithm>
#include <cmath>

#include "metro/core/error.h"
#include "metro/ingest/external_sort.h"
#include "metro/ingest/record_file.h"
#include "metro/io/mesh_reader.h"
#include "metro/run/run_file.h"
#include "io/ply_writer.h"
#include "answers/texture.h"

namespace metro {


// The pivot mesh of a side: where the run file says, unless --mesh says otherwise; it must
// still have the faces the run sampled.
std::string run_pivot_path(const RunSummary& s, Side side, const std::string& mesh) {
  const std::string p = !mesh.empty() ? mesh : (side == Side::forward ? s.identity.mesh_a : s.identity.mesh_b);
  if (mesh.empty()) {
    struct stat st {};
    const std::uint64_t size = side == Side::forward ? s.identity.size_a : s.identity.size_b;
    if (::stat(p.c_str(), &st) != 0)
      throw ParseError(p, ParseError::Where::none, 0, "cannot open the run's pivot mesh (moved? give --mesh PATH)");
    if (static_cast<std::uint64_t>(st.st_size) != size)
      throw MismatchError(p + ": the pivot mesh changed since the run (its size differs); give --mesh PATH to use it anyway");
  }
  return p;
}

void check_pivot_faces(const std::string& mesh, std::uint64_t seen, std::uint64_t expected, bool end) {
  if (seen > expected) throw MismatchError(mesh + ": more faces than the run sampled: not the run's pivot");
  if (end && seen != expected) throw MismatchError(mesh + ": fewer faces than the run sampled: not the run's pivot");
}

std::array<std::uint8_t, 3> error_color(double e, double top) {
  double t = top > 0 ? std::clamp(e / top, 0.0, 1.0) : 0.0;
  if (!std::isfinite(t)) t = 1.0;
  // blue, cyan, green, yellow, red at 0, 1/4, 1/2, 3/4, 1.
  static const double stops[5][3] = {{0, 0, 255}, {0, 255, 255}, {0, 255, 0}, {255, 255, 0}, {255, 0, 0}};
  const double x = t * 4;
  const int k = std::min(3, static_cast<int>(x));
  const double f = x - k;
  std::array<std::uint8_t, 3> c;
  for (int i = 0; i < 3; ++i) c[i] = static_cast<std::uint8_t>(std::lround(stops[k][i] + (stops[k + 1][i] - stops[k][i]) * f));
  return c;
}

std::array<std::uint8_t, 3> signed_error_color(double e, double top) {
  double t = top > 0 ? std::clamp(e / top, -1.0, 1.0) : 0.0;
  if (!std::isfinite(t)) t = e > 0 ? 1.0 : -1.0;
  const double a = std::fabs(t);
  const auto lo = static_cast<std::uint8_t>(std::lround(255 * a)), hi = static_cast<std::uint8_t>(std::lround(255 * (1 - a)));
  if (t < 0) return {lo, hi, 0};  // green to red
  return {0, hi, lo};             // green to blue
}

namespace {

#pragma pack(push, 1)
struct FaceRow {
  std::uint64_t face;
  double sum, weight, upper;
  std::uint32_t count;
  bool operator<(const FaceRow& o) const { return face < o.face; }
};
struct VertexValue {  // one face's value at one of its corners
  std::uint32_t v;
  double value;
  bool operator<(const VertexValue& o) const { return v != o.v ? v < o.v : value < o.value; }
};
#pragma pack(pop)

std::string pivot_path(const RunSummary& s, const ColorizeOptions& o) { return run_pivot_path(s, o.side, o.mesh); }

// Each face's sum |e| w, sum w, count and certified upper bound, in face order: the side's
// face datasets once it is done; for a partial run, the committed chunks' rows, sorted.
class FaceRows {
public:
  FaceRows(const RunFile& run, Side side, bool done, std::size_t memory, TempDir& tmp)
      : run_(run), side_(side), done_(done), sorter_(memory, tmp, "face-rows") {
    if (done) return;
    std::vector<std::uint64_t> f;
    std::vector<double> s, w, m, u;
    std::vector<std::uint32_t> c;
    const std::uint64_t n = run.chunk_face_rows(side);
    for_each_row_block(n, [&](std::uint64_t first, std::size_t k) {
      run.read_chunk_faces(side, first, k, f, s, w, m, c, u);
      for (std::size_t i = 0; i < k; ++i) sorter_.push({f[i], s[i], w[i], u[i], c[i]});
    });
    sorter_.finish();
    have_ = sorter_.next(next_);
  }
  // The rows of faces [first, first + n).
  void read(std::uint64_t first, std::size_t n, std::vector<double>& sum, std::vector<double>& weight,
            std::vector<std::uint32_t>& count, std::vector<double>& upper) {
    if (done_) {
      run_.read_faces(side_, first, n, sum, weight, max_, count);
      if (!run_.read_face_upper(side_, first, n, upper)) upper.assign(n, 0);
      return;
    }
    sum.assign(n, 0);
    weight.assign(n, 0);
    count.assign(n, 0);
    upper.assign(n, 0);
    while (have_ && next_.face < first + n) {
      if (next_.face >= first) {
        sum[next_.face - first] = next_.sum;
        weight[next_.face - first] = next_.weight;
        count[next_.face - first] = next_.count;
        upper[next_.face - first] = next_.upper;
      }
      have_ = sorter_.next(next_);
    }
  }

private:
  const RunFile& run_;
  Side side_;
  bool done_;
  ExternalSorter<FaceRow> sorter_;
  FaceRow next_{};
  bool have_ = false;
  std::vector<double> max_;
};

void colorize_vertices(const RunFile& run, const RunSummary& sum, const ColorizeOptions& o, double top, const Control& ctl) {
  const std::string mesh = pivot_path(sum, o);
  const MeshStats& stats = o.side == Side::forward ? sum.a : sum.b;
  TempDir tmp(o.tmp_dir, "metro-color");
  FaceRows rows(run, o.side, sum.side_done[side_index(o.side)], static_cast<std::size_t>(o.memory / 4), tmp);
  ExternalSorter<VertexValue> values(static_cast<std::size_t>(o.memory / 4), tmp, "values");
  // Pass 1: each face's mean error (or its upper bound) to its corners. Soups (STL) have no
  // shared vertices: their corners are written apart, each with its face's colour.
  const bool by_upper = o.mode == ColorMode::upper;
  std::uint64_t corners = 0;
  bool soup = false;
  {
    auto reader = open_mesh(mesh);
    soup = reader->soup();
    MeshChunk chunk;
    std::vector<double> fsum, fw, fup;
    std::vector<std::uint32_t> fcount;
    ctl.begin("colours: faces of " + mesh, reader->bytes_total(), "bytes");
    std::uint64_t face = 0;
    while (reader->next(chunk, kReadChunk)) {
      const std::size_t nf = chunk.faces.size() + chunk.soup.size();
      check_pivot_faces(mesh, face + nf, stats.faces, false);
      rows.read(face, nf, fsum, fw, fcount, fup);
      for (std::size_t i = 0; i < nf; ++i) {
        if (!by_upper && fcount[i] == 0) continue;
        const double value = by_upper ? fup[i] : fsum[i] / fw[i];
        for (int k = 0; k < 3; ++k) {
          const std::uint64_t v = soup ? 3 * (face + i) + static_cast<std::uint64_t>(k) : chunk.faces[i][k];
          values.push({static_cast<std::uint32_t>(v), value});
        }
      }
      face += nf;
      corners += 3 * nf;
      ctl.update(reader->bytes_read());
      ctl.check();
    }
    ctl.end();
    check_pivot_faces(mesh, face, stats.faces, true);
  }
  values.finish();
  // Pass 2: the mesh again, each vertex with the mean of its faces' values (the largest, by
  // upper bound: what no point of those faces exceeds).
  detail::PlyLayout layout;
  layout.double_coords = !stats.float_coordinates;
  layout.color = layout.quality = true;
  layout.comments = {std::string(by_upper ? "metro per-vertex certified bound: quality = largest upper bound of the incident faces"
                                          : "metro per-vertex error: quality = mean error of the incident faces") +
                     ", colour top " + std::to_string(top)};
  const std::uint64_t nv = soup ? corners : stats.vertices;
  detail::PlyWriter out(o.out, layout, nv, stats.faces);
  VertexValue next{};
  bool have = values.next(next);
  auto vertex_value = [&](std::uint64_t v, double& mean) {
    double total = 0;
    std::uint32_t n = 0;
    while (have && next.v < v) have = values.next(next);
    while (have && next.v == v) {
      const double value = next.value;  // (a packed record's: no reference to it)
      total = by_upper ? std::max(total, value) : total + value;
      ++n;
      have = values.next(next);
    }
    if (n) mean = by_upper ? total : total / n;
    return n > 0;
  };
  const std::uint8_t grey[3] = {128, 128, 128};
  auto reader = open_mesh(mesh);
  MeshChunk chunk;
  std::uint64_t v = 0, face = 0;
  std::vector<Face> faces;  // indexed formats give vertices first, then faces; buffer the faces
  ctl.begin("colours: writing " + o.out, reader->bytes_total(), "bytes");
  TempDir ftmp(o.tmp_dir, "metro-color-faces");
  RecordWriter<Face> face_file(ftmp.file("faces"), std::size_t(1) << 20);
  while (reader->next(chunk, kReadChunk)) {
    for (const Vec3& p : chunk.vertices) {
      double mean = 0;
      if (vertex_value(v++, mean)) {
        auto c = error_color(mean, top);
        out.vertex(p, c.data(), static_cast<float>(mean));
      } else {
        out.vertex(p, grey, 0);
      }
    }
    for (const Face& f : chunk.faces) face_file.push(f);
    for (const Triangle& t : chunk.soup) {
      for (int k = 0; k < 3; ++k) {
        double mean = 0;
        if (vertex_value(v++, mean)) {
          auto c = error_color(mean, top);
          out.vertex(t[k], c.data(), static_cast<float>(mean));
        } else {
          out.vertex(t[k], grey, 0);
        }
      }
      face_file.push({static_cast<std::uint32_t>(3 * face), static_cast<std::uint32_t>(3 * face + 1),
                      static_cast<std::uint32_t>(3 * face + 2)});
      ++face;
    }
    ctl.update(reader->bytes_read());
    ctl.check();
  }
  face_file.close();
  // A PLY's vertices come before its faces: the faces were kept on the side.
  RecordReader<Face> fr(ftmp.file("faces"), std::size_t(1) << 20);
  Face f;
  while (fr.next(f)) out.face(f.data());
  out.close();
  ctl.end();
}

}  // namespace

void colorize(const RunFile& run, const ColorizeOptions& o, const Control& ctl) {
  const RunSummary sum = run.summary();
  if (o.side == Side::backward && !sum.identity.symmetric)
    throw UsageError("the run has no backward side (it was not made with -s)");
  if (!sum.side_done[side_index(o.side)] && !o.partial)
    throw MismatchError(run.path() + ": the " + std::string(side_name(o.side)) +
                        " side is not complete (resume it, or colour what is committed with --partial)");
  const std::size_t s = side_index(o.side);
  if (o.mode == ColorMode::upper && !sum.bounds[s])
    throw UsageError("--mode upper needs the certified bounds, and this run was made with --no-bounds");
  const double top = o.max_error ? *o.max_error
                                 : (o.mode == ColorMode::upper ? sum.bounds[s]->upper : sum.accumulator[s].stats().max);
  if (o.mode == ColorMode::vertex || o.mode == ColorMode::upper) return colorize_vertices(run, sum, o, top, ctl);
  if (sum.identity.montecarlo)
    throw UsageError("error textures need the raster of scan conversion; this run used Monte Carlo sampling (-r)");
  detail::write_texture(run, sum, o, pivot_path(sum, o), top, ctl);
}

void write_visual_outputs(const CompareOptions& o, const RunFile& run, std::uint64_t memory, const Control& ctl) {
  if (o.text_only) return;
  if (o.color.empty() && o.color_mode == ColorMode::vertex) return;
  ColorizeOptions c;
  c.mode = o.color_mode;
  c.max_error = o.max_error;
  c.memory = memory / 2;
  c.tmp_dir = o.tmp_dir;
  c.out = o.color;
  if (c.out.empty()) {
    std::string stem = base_name(o.mesh_a);
    stem = stem.substr(0, stem.find_last_of('.'));
    c.out = stem + (o.color_mode == ColorMode::signed_texture ? "_signed_error.obj" : "_error.obj");
  }
  colorize(run, c, ctl);
}

}  // namespace metro
