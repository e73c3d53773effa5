#include "metro/answers/query.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iterator>

#include "io/font5x7.h"
#include "metro/answers/colorize.h"
#include "metro/core/error.h"
#include "metro/accumulate/exact_sum.h"
#include "metro/ingest/external_sort.h"
#include "metro/ingest/record_file.h"
#include "metro/ingest/ingest.h"
#include "metro/ingest/union_find.h"
#include "metro/core/json.h"
#include "metro/io/mesh_reader.h"
#include "io/png_writer.h"
#include "io/ply_writer.h"

namespace metro {

namespace {
constexpr std::size_t kBlock = kRunRowBlock;
}  // namespace

RunSummary query_summary(const RunFile& run, Side side, bool partial) {
  RunSummary s = run.summary();
  if (side == Side::backward && !s.identity.symmetric)
    throw UsageError(run.path() + ": the run has no backward side (it was made without -s)");
  if (!s.complete && !partial)
    throw MismatchError(run.path() + ": the run is not complete (" + std::to_string(s.chunks_committed[0]) + " of " +
                        std::to_string(s.chunks_planned[0]) +
                        " forward chunks committed); resume it with --resume, or ask with --partial");
  return s;
}

// ---- histogram ----

HistogramResult query_histogram(const RunFile& run, Side side, unsigned nbins, std::optional<double> max_error,
                                bool signed_errors, const Control& ctl, std::uint8_t include) {
  HistogramResult h;
  h.side = side;
  h.signed_errors = signed_errors;
  const SideAccumulator acc = run.committed_accumulator(side);
  h.top = max_error ? *max_error : acc.stats().max;
  const std::uint64_t n = run.samples(side);
  SampleColumns b;
  if (!max_error && include) {
    // Samples counted apart taken back: the top is the largest |e| of those asked for.
    for_each_row_block(n, [&](std::uint64_t first, std::size_t k) {
      run.read_samples(side, first, k, b, Column::distance | Column::flag);
      const std::size_t kept = keep_included(b, k, include);
      for (std::size_t i = 0; i < kept; ++i) h.top = std::max(h.top, std::fabs(b.distance[i]));
      ctl.check();
    });
  }
  const double lo = signed_errors ? -h.top : 0.0;
  const HistogramBinning binning(lo, h.top, nbins);
  std::vector<std::uint64_t> counts(nbins, 0);
  std::vector<ExactSum> area(nbins);
  ExactSum total;
  ctl.begin("histogram", n, "samples");
  for (std::uint64_t first = 0; first < n; first += kBlock) {
    const std::size_t k = static_cast<std::size_t>(std::min<std::uint64_t>(kBlock, n - first));
    run.read_samples(side, first, k, b, Column::distance | Column::weight | Column::flag);
    const std::size_t kept = keep_included(b, k, include);
    for (std::size_t i = 0; i < kept; ++i) {
      const double e = signed_errors ? b.distance[i] : std::fabs(b.distance[i]);
      const std::size_t bin = binning.bin(e);
      ++counts[bin];
      area[bin].add(b.weight[i]);
      total.add(b.weight[i]);
    }
    ctl.update(first + k);
    ctl.check();
  }
  ctl.end();
  for (unsigned i = 0; i < nbins; ++i) {
    h.bins.push_back({binning.edge(i), binning.edge(i + 1), counts[i], area[i].value()});
    h.samples += counts[i];
  }
  h.area = total.value();
  return h;
}

std::string HistogramResult::to_csv() const {
  std::string s = "lower,upper,samples,area\n";
  for (const auto& b : bins)
    s += format_double(b.lower) + "," + format_double(b.upper) + "," + std::to_string(b.samples) + "," + format_double(b.area) + "\n";
  return s;
}

std::string HistogramResult::to_json() const {
  std::string out;
  JsonWriter j(out, 2);
  j.begin_object();
  j.field("side", side_name(side));
  j.field("signed", signed_errors);
  j.field("top", top);
  j.field("samples", samples);
  j.field("area", area);
  j.key("bins").begin_array();
  for (const auto& b : bins) {
    j.raw("{\"lower\": " + format_double(b.lower) + ", \"upper\": " + format_double(b.upper) +
          ", \"samples\": " + std::to_string(b.samples) + ", \"area\": " + format_double(b.area) + "}");
  }
  j.end_array();
  j.end_object();
  return out + "\n";
}

namespace {

class Canvas {
public:
  Canvas(int w, int h) : w_(w), h_(h), px_(static_cast<std::size_t>(3) * w * h, 255) {}
  void set(int x, int y, const std::array<std::uint8_t, 3>& c) {
    if (x < 0 || y < 0 || x >= w_ || y >= h_) return;
    const std::size_t at = 3 * (static_cast<std::size_t>(y) * static_cast<std::size_t>(w_) + static_cast<std::size_t>(x));
    px_[at] = c[0];
    px_[at + 1] = c[1];
    px_[at + 2] = c[2];
  }
  void rect(int x0, int y0, int x1, int y1, const std::array<std::uint8_t, 3>& c) {
    for (int y = std::min(y0, y1); y <= std::max(y0, y1); ++y)
      for (int x = std::min(x0, x1); x <= std::max(x0, x1); ++x) set(x, y, c);
  }
  // Text at (x, y) top-left, each font pixel `scale` x `scale`.
  int text(int x, int y, const std::string& s, int scale = 2, std::array<std::uint8_t, 3> c = {0, 0, 0}) {
    for (char ch : s) {
      const std::uint8_t* g = detail::glyph(ch);
      for (int r = 0; r < 7; ++r)
        for (int col = 0; col < 5; ++col)
          if (g[r] & (0x10 >> col)) rect(x + col * scale, y + r * scale, x + col * scale + scale - 1, y + r * scale + scale - 1, c);
      x += 6 * scale;
    }
    return x;
  }
  static int text_width(const std::string& s, int scale = 2) { return static_cast<int>(s.size()) * 6 * scale; }
  void write(const std::string& path) const {
    detail::PngWriter png(path, static_cast<std::uint32_t>(w_), static_cast<std::uint32_t>(h_));
    for (int y = 0; y < h_; ++y) png.row(px_.data() + static_cast<std::size_t>(3) * w_ * y);
    png.close();
  }

private:
  int w_, h_;
  std::vector<std::uint8_t> px_;
};

std::string short_num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.3g", v);
  return b;
}

}  // namespace

void plot_histogram(const HistogramResult& h, const std::string& title, const std::string& png, int width, int height) {
  Canvas c(width, height);
  const int left = 90, right = 60, top = 50, bottom = 70;
  const int pw = width - left - right, ph = height - top - bottom;
  double peak = 0;
  for (const auto& b : h.bins) peak = std::max(peak, h.area > 0 ? b.area / h.area : 0.0);
  if (!(peak > 0)) peak = 1;
  const std::array<std::uint8_t, 3> grey{200, 200, 200}, black{0, 0, 0};
  // Grid and y ticks: % of the sampled area.
  for (int t = 0; t <= 4; ++t) {
    const int y = top + ph - ph * t / 4;
    c.rect(left, y, left + pw, y, grey);
    const std::string label = short_num(100 * peak * t / 4) + "%";
    c.text(left - 8 - Canvas::text_width(label), y - 7, label);
  }
  // Bars, coloured with the error ramp.
  const std::size_t n = h.bins.size();
  for (std::size_t i = 0; i < n; ++i) {
    const auto& b = h.bins[i];
    const double fi = static_cast<double>(i), fn = static_cast<double>(n);
    const int x0 = left + static_cast<int>(pw * fi / fn);
    const int x1 = std::max(x0, left + static_cast<int>(pw * (fi + 1) / fn) - 1);
    const double f = h.area > 0 ? b.area / h.area / peak : 0.0;
    const int bar = static_cast<int>(std::lround(f * ph));
    if (bar <= 0) continue;
    const double mid = 0.5 * (b.lower + b.upper);
    const auto col = h.signed_errors ? signed_error_color(mid, h.top) : error_color(mid, h.top);
    c.rect(x0, top + ph - bar, x1, top + ph, col);
  }
  // Axes and x ticks: the error, in model units.
  c.rect(left, top, left + 1, top + ph, black);
  c.rect(left, top + ph, left + pw, top + ph + 1, black);
  const double lo = h.bins.empty() ? 0 : h.bins.front().lower, hi = h.bins.empty() ? 0 : h.bins.back().upper;
  for (int t = 0; t <= 4; ++t) {
    const int x = left + pw * t / 4;
    c.rect(x, top + ph, x + 1, top + ph + 6, black);
    const std::string label = short_num(lo + (hi - lo) * t / 4);
    c.text(x - Canvas::text_width(label) / 2, top + ph + 12, label);
  }
  const std::string xlabel = std::string(h.signed_errors ? "signed error" : "error") + " (model units)";
  c.text(left + pw / 2 - Canvas::text_width(xlabel) / 2, height - 26, xlabel);
  c.text(8, top - 30, "area", 2);
  c.text(left, 12, title, 2);
  c.write(png);
}

// ---- region ----

SideAccumulator query_region(const RunFile& run, Side side, const Vec3& lo, const Vec3& hi, std::uint64_t* chunks_read,
                             const Control& ctl, std::uint8_t include) {
  // The box rounded outwards to float: a sample whose exact position is inside the box is
  // inside for its float32 position too.
  auto down = [](double x) {
    float f = static_cast<float>(x);
    return static_cast<double>(f) > x ? std::nextafter(f, -INFINITY) : f;
  };
  auto up = [](double x) {
    float f = static_cast<float>(x);
    return static_cast<double>(f) < x ? std::nextafter(f, INFINITY) : f;
  };
  const float flo[3] = {down(lo.x), down(lo.y), down(lo.z)}, fhi[3] = {up(hi.x), up(hi.y), up(hi.z)};
  SideAccumulator acc;
  std::uint64_t read = 0;
  SampleColumns b;
  const auto chunks = run.chunks(side);
  ctl.begin("region", chunks.size(), "chunks");
  for (std::size_t k = 0; k < chunks.size(); ++k) {
    const auto& c = chunks[k];
    const bool misses = c.bounds[0] > hi.x || c.bounds[1] > hi.y || c.bounds[2] > hi.z || c.bounds[3] < lo.x ||
                        c.bounds[4] < lo.y || c.bounds[5] < lo.z;
    if (misses || c.samples == 0) continue;
    ++read;
    for (std::uint64_t first = c.first_sample; first < c.first_sample + c.samples; first += kBlock) {
      const std::size_t n = static_cast<std::size_t>(std::min<std::uint64_t>(kBlock, c.first_sample + c.samples - first));
      run.read_samples(side, first, n, b, Column::position | Column::distance | Column::weight | Column::flag);
      const std::size_t kept = keep_included(b, n, include);
      for (std::size_t i = 0; i < kept; ++i) {
        const float* p = &b.position[3 * i];
        if (p[0] < flo[0] || p[1] < flo[1] || p[2] < flo[2] || p[0] > fhi[0] || p[1] > fhi[1] || p[2] > fhi[2]) continue;
        acc.add(b.distance[i], b.weight[i]);
      }
      ctl.check();
    }
    ctl.update(k + 1);
  }
  ctl.end();
  if (chunks_read) *chunks_read = read;
  return acc;
}

// ---- above ----

namespace {
// The faces with a sample above the threshold (visited in face order, each once) and the
// samples' count and area; with `possible`, the faces whose certified upper bound is above
// it instead (the committed chunks' rows for a partial run), a list that misses none.
template <class Visit>
void for_faces_above(const RunFile& run, Side side, double threshold, bool possible, std::size_t memory,
                     const std::string& tmp_dir, const Control& ctl, std::uint8_t include, ExactSum* area,
                     std::uint64_t* samples, Visit&& visit) {
  TempDir tmp(tmp_dir, "metro-above");
  ExternalSorter<std::uint64_t> faces(memory, tmp, "faces");
  const std::uint64_t n = run.samples(side);
  SampleColumns b;
  if (area || samples || !possible) {
    ctl.begin("above", n, "samples");
    for (std::uint64_t first = 0; first < n; first += kBlock) {
      const std::size_t k = static_cast<std::size_t>(std::min<std::uint64_t>(kBlock, n - first));
      run.read_samples(side, first, k, b, Column::distance | Column::weight | Column::face | Column::flag);
      const std::size_t kept = keep_included(b, k, include);
      for (std::size_t i = 0; i < kept; ++i) {
        if (!(std::fabs(b.distance[i]) > threshold)) continue;
        if (area) area->add(b.weight[i]);
        if (samples) ++*samples;
        if (!possible) faces.push(b.face[i]);
      }
      ctl.update(first + k);
      ctl.check();
    }
    ctl.end();
  }
  if (possible) {
    const RunSummary sum = run.summary();
    const std::size_t s = side_index(side);
    if (!sum.bounds[s]) throw UsageError("--possible needs the certified bounds, and this run was made with --no-bounds");
    std::vector<double> upper, fs, fw, fm;
    std::vector<std::uint64_t> ids;
    std::vector<std::uint32_t> fc;
    if (sum.side_done[s]) {
      const MeshStats& pivot = side == Side::forward ? sum.a : sum.b;
      for_each_row_block(pivot.faces, [&](std::uint64_t first, std::size_t k) {
        run.read_face_upper(side, first, k, upper);
        for (std::size_t i = 0; i < k; ++i)
          if (!(upper[i] <= threshold)) faces.push(first + i);  // (a NaN bound excludes nothing)
        ctl.check();
      });
    } else {
      for_each_row_block(run.chunk_face_rows(side), [&](std::uint64_t first, std::size_t k) {
        run.read_chunk_faces(side, first, k, ids, fs, fw, fm, fc, upper);
        for (std::size_t i = 0; i < k; ++i)
          if (!(upper[i] <= threshold)) faces.push(ids[i]);
        ctl.check();
      });
    }
  }
  faces.finish();
  std::uint64_t f, last = ~std::uint64_t(0);
  while (faces.next(f)) {
    if (f != last) visit(f);
    last = f;
  }
}
}  // namespace

std::vector<ErrorRegion> query_regions(const RunFile& run, Side side, const std::vector<std::uint64_t>& selected,
                                       const std::string& mesh, std::size_t memory, const std::string& tmp_dir,
                                       const Control& ctl) {
  if (!run.side_done(side))
    throw UsageError(std::string("--regions needs the ") + side_name(side) + " side done (resume the run first)");
  // The selected faces' corners, from the pivot mesh in file order.
  const std::size_t n = selected.size();
  std::vector<Triangle> tri(n);
  std::size_t at = 0;
  TempDir tmp(tmp_dir, "metro-regions");
  stream_faces(mesh, memory, tmp, ctl, [&](std::uint32_t face, const Face&, const Triangle& t) {
    if (at < n && selected[at] == face) tri[at++] = t;
  });
  if (at != n) throw MismatchError(mesh + ": the pivot mesh has fewer faces than the run sampled; give --mesh PATH");
  // Faces sharing an edge: the edges as (lower corner, upper corner) by coordinates, sorted.
  struct Edge {
    Vec3 a, b;
    std::uint32_t face;
    bool operator<(const Edge& o) const {
      for (int k = 0; k < 3; ++k)
        if (a[k] != o.a[k]) return a[k] < o.a[k];
      for (int k = 0; k < 3; ++k)
        if (b[k] != o.b[k]) return b[k] < o.b[k];
      return face < o.face;
    }
    bool same(const Edge& o) const { return a == o.a && b == o.b; }
  };
  auto lexless = [](const Vec3& p, const Vec3& q) {
    for (int k = 0; k < 3; ++k)
      if (p[k] != q[k]) return p[k] < q[k];
    return false;
  };
  std::vector<Edge> edges;
  edges.reserve(3 * n);
  for (std::size_t i = 0; i < n; ++i)
    for (int k = 0; k < 3; ++k) {
      Vec3 p = tri[i][k] + Vec3{0.0, 0.0, 0.0}, q = tri[i][(k + 1) % 3] + Vec3{0.0, 0.0, 0.0};  // (-0 is 0)
      if (lexless(q, p)) std::swap(p, q);
      edges.push_back({p, q, static_cast<std::uint32_t>(i)});
    }
  std::sort(edges.begin(), edges.end());
  UnionFind joined(n, memory, tmp, "regions");  // (roots: each region's lowest face)
  for (std::size_t e = 1; e < edges.size(); ++e)
    if (edges[e].same(edges[e - 1])) joined.unite(edges[e].face, edges[e - 1].face);
  // Each face's largest error, from faces/max.
  std::vector<double> face_max(n, 0.0);
  {
    std::vector<double> sum, weight, mx;
    std::vector<std::uint32_t> count;
    for (std::size_t i = 0; i < n;) {
      // A block's rows up to its last selected face.
      const std::uint64_t first = selected[i] / kBlock * kBlock;
      std::size_t j = i;
      while (j < n && selected[j] < first + kBlock) ++j;
      run.read_faces(side, first, static_cast<std::size_t>(selected[j - 1] - first + 1), sum, weight, mx, count);
      for (; i < j; ++i) face_max[i] = mx[static_cast<std::size_t>(selected[i] - first)];
      ctl.check();
    }
  }
  // The regions, numbered by their lowest face (the root: union by the lower index).
  std::vector<std::int64_t> region_of(n, -1);
  std::vector<ErrorRegion> regions;
  std::vector<ExactSum> area, cx, cy, cz;
  std::vector<Box3> boxes;
  for (std::size_t i = 0; i < n; ++i) {
    const auto r = static_cast<std::size_t>(joined.find(i));
    if (region_of[r] < 0) {
      region_of[r] = static_cast<std::int64_t>(regions.size());
      regions.emplace_back();
      regions.back().first_face = selected[r];
      area.emplace_back();
      cx.emplace_back();
      cy.emplace_back();
      cz.emplace_back();
      boxes.emplace_back();
    }
    const auto g = static_cast<std::size_t>(region_of[r]);
    ErrorRegion& reg = regions[g];
    const Triangle& t = tri[i];
    const double a = 0.5 * norm(cross(t[1] - t[0], t[2] - t[0]));
    const Vec3 c = (t[0] + t[1] + t[2]) / 3.0;
    ++reg.faces;
    area[g].add(a);
    cx[g].add(a * c.x);
    cy[g].add(a * c.y);
    cz[g].add(a * c.z);
    for (int k = 0; k < 3; ++k) boxes[g].add(t[k]);
    reg.max = std::max(reg.max, face_max[i]);
  }
  for (std::size_t g = 0; g < regions.size(); ++g) {
    ErrorRegion& reg = regions[g];
    reg.area = area[g].value();
    reg.lo = boxes[g].lo;
    reg.hi = boxes[g].hi;
    reg.centroid =
        reg.area > 0 ? Vec3{cx[g].value(), cy[g].value(), cz[g].value()} / reg.area : (reg.lo + reg.hi) * 0.5;
  }
  std::sort(regions.begin(), regions.end(), [](const ErrorRegion& a, const ErrorRegion& b) {
    return a.max != b.max ? a.max > b.max : a.first_face < b.first_face;
  });
  return regions;
}

AboveResult query_above(const RunFile& run, Side side, double threshold, bool possible, std::uint64_t max_ids,
                        std::size_t memory, const std::string& tmp_dir, const Control& ctl, std::uint8_t include) {
  AboveResult r;
  ExactSum area;
  for_faces_above(run, side, threshold, possible, memory, tmp_dir, ctl, include, &area, &r.samples, [&](std::uint64_t f) {
    ++r.faces;
    if (r.face_ids.size() < max_ids) r.face_ids.push_back(f);
  });
  r.area = area.value();
  return r;
}

void write_faces_above(const RunFile& run, Side side, double threshold, bool possible, const std::string& mesh,
                       const std::string& out, std::size_t memory, const std::string& tmp_dir, const Control& ctl,
                       std::uint8_t include) {
  const RunSummary sum = run.summary();
  const MeshStats& stats = side == Side::forward ? sum.a : sum.b;
  TempDir tmp(tmp_dir, "metro-above-out");
  RecordWriter<std::uint64_t> ids(tmp.file("ids"), std::size_t(1) << 20);
  for_faces_above(run, side, threshold, possible, memory / 2, tmp_dir, ctl, include, nullptr, nullptr,
                  [&](std::uint64_t f) { ids.push(f); });
  const std::uint64_t selected = ids.count();
  ids.close();
  detail::PlyLayout layout;
  layout.double_coords = !stats.float_coordinates;
  layout.comments = {"metro: the faces of " + base_name(mesh) +
                     (possible ? " whose certified upper bound exceeds " : " with a sample farther than ") +
                     format_double(threshold)};
  auto reader = open_mesh(mesh);
  const bool soup = reader->soup();
  detail::PlyWriter w(out, layout, soup ? 3 * selected : stats.vertices, selected);
  RecordReader<std::uint64_t> sel(tmp.file("ids"), std::size_t(1) << 20);
  std::uint64_t next = 0, face = 0, written = 0;
  bool have = sel.next(next);
  RecordWriter<Face> faces(tmp.file("faces"), std::size_t(1) << 20);
  MeshChunk c;
  while (reader->next(c, kReadChunk)) {
    for (const Vec3& p : c.vertices) w.vertex(p);
    for (const Face& f : c.faces) {
      if (have && next == face) {
        faces.push(f);
        have = sel.next(next);
      }
      ++face;
    }
    for (const Triangle& t : c.soup) {
      if (have && next == face) {
        for (const Vec3& p : t) w.vertex(p);
        faces.push({static_cast<std::uint32_t>(3 * written), static_cast<std::uint32_t>(3 * written + 1),
                    static_cast<std::uint32_t>(3 * written + 2)});
        ++written;
        have = sel.next(next);
      }
      ++face;
    }
    ctl.check();
  }
  faces.close();
  RecordReader<Face> fr(tmp.file("faces"), std::size_t(1) << 20);
  Face f;
  while (fr.next(f)) w.face(f.data());
  w.close();
}

}  // namespace metro
