#include "answers/html_mesh.h"

#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <unordered_map>
#include <unordered_set>

#include "metro/answers/colorize.h"
#include "metro/core/error.h"
#include "metro/core/temp_dir.h"
#include "metro/ingest/record_file.h"
#include "metro/io/mesh_reader.h"
#include "metro/sampling/sample_columns.h"

namespace metro::detail {

namespace {

constexpr float kNone = std::numeric_limits<float>::quiet_NaN();

// Every sample of the figures (none counted apart) of the side, block by block:
// visit(columns, n).
template <class Visit>
void for_each_sample_block(const RunFile& run, Side side, ColumnSet what, Visit&& visit) {
  SampleColumns cols;
  for_each_row_block(run.samples(side), [&](std::uint64_t first, std::size_t n) {
    run.read_samples(side, first, n, cols, what | Column::flag);
    visit(cols, keep_included(cols, n, 0));
  });
}

// The pivot whole, each vertex with the mean of its sampled faces' values.
HtmlMesh whole(const RunFile& run, const MeshStats& stats, Side side, const std::string& mesh, const Control& ctl) {
  HtmlMesh m;
  auto reader = open_mesh(mesh);
  MeshChunk chunk;
  ctl.begin("html: reading " + mesh, reader->bytes_total(), "bytes");
  while (reader->next(chunk, kReadChunk)) {
    for (const Vec3& p : chunk.vertices)
      for (int k = 0; k < 3; ++k) m.positions.push_back(static_cast<float>(p[k]));
    for (const Face& f : chunk.faces) m.index.insert(m.index.end(), f.begin(), f.end());
    for (const Triangle& t : chunk.soup) {  // a soup's corners apart, each with its face's value
      for (int c = 0; c < 3; ++c) {
        m.index.push_back(static_cast<std::uint32_t>(m.positions.size() / 3));
        for (int k = 0; k < 3; ++k) m.positions.push_back(static_cast<float>(t[c][k]));
      }
    }
    check_pivot_faces(mesh, m.index.size() / 3, stats.faces, false);
    ctl.update(reader->bytes_read());
    ctl.check();
  }
  ctl.end();
  const std::uint64_t nf = m.index.size() / 3;
  check_pivot_faces(mesh, nf, stats.faces, true);
  std::vector<double> face_mean(nf, std::nan("")), signed_sum(nf, 0.0), weight(nf, 0.0);
  std::vector<double> s, w, mx;
  std::vector<std::uint32_t> c;
  for_each_row_block(nf, [&](std::uint64_t first, std::size_t n) {
    run.read_faces(side, first, n, s, w, mx, c);
    for (std::size_t i = 0; i < n; ++i)
      if (c[i] > 0) face_mean[first + i] = s[i] / w[i], weight[first + i] = w[i];
  });
  for_each_sample_block(run, side, Column::distance | Column::weight | Column::face,
                        [&](const SampleColumns& cols, std::size_t n) {
                          for (std::size_t i = 0; i < n; ++i)
                            if (cols.face[i] < nf) signed_sum[cols.face[i]] += cols.distance[i] * cols.weight[i];
                        });
  const std::size_t nv = m.positions.size() / 3;
  std::vector<double> vsum(nv, 0.0), vsigned(nv, 0.0);
  std::vector<std::uint32_t> vcount(nv, 0);
  for (std::uint64_t f = 0; f < nf; ++f) {
    if (!(weight[f] > 0)) continue;
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t v = m.index[3 * f + k];
      vsum[v] += face_mean[f];
      vsigned[v] += signed_sum[f] / weight[f];
      ++vcount[v];
    }
  }
  m.error.resize(nv);
  m.signed_error.resize(nv);
  for (std::size_t v = 0; v < nv; ++v) {
    m.error[v] = vcount[v] ? static_cast<float>(vsum[v] / vcount[v]) : kNone;
    m.signed_error[v] = vcount[v] ? static_cast<float>(vsigned[v] / vcount[v]) : kNone;
  }
  m.source_faces = nf;
  m.source_vertices = stats.vertices;
  return m;
}

struct Triple {
  std::uint32_t a, b, c;
  bool operator==(const Triple& o) const { return a == o.a && b == o.b && c == o.c; }
};
struct TripleHash {
  std::size_t operator()(const Triple& t) const {
    std::uint64_t h = (static_cast<std::uint64_t>(t.a) * 0x9E3779B97F4A7C15ull) ^ (t.b + 0x632BE59BD9B4E019ull + (t.a << 6));
    h ^= (static_cast<std::uint64_t>(t.c) * 0xC2B2AE3D27D4EB4Full) + (h >> 29);
    return static_cast<std::size_t>(h);
  }
};

// The clusters of one cell size.
class Clusters {
public:
  Clusters(const MeshStats& stats, double cell) : lo_(stats.bbox.lo), cell_(cell) {}

  // The cluster of a point (a new one if its cell has none); with `create` false, -1 when
  // the cell has none.
  std::int64_t of(const Vec3& p, bool create) {
    std::uint64_t key = 0;
    for (int k = 0; k < 3; ++k) {
      const double x = std::floor((p[k] - lo_[k]) / cell_);
      key = key << 21 | static_cast<std::uint64_t>(std::clamp(x, 0.0, 2097151.0));
    }
    auto it = ids_.find(key);
    if (it != ids_.end()) return it->second;
    if (!create) return -1;
    const auto id = static_cast<std::uint32_t>(count_.size());
    ids_.emplace(key, id);
    sum_.insert(sum_.end(), {0.0, 0.0, 0.0});
    count_.push_back(0);
    return id;
  }
  std::uint32_t add(const Vec3& p) {
    const auto id = static_cast<std::uint32_t>(of(p, true));
    for (int k = 0; k < 3; ++k) sum_[3 * id + k] += p[k];
    ++count_[id];
    return id;
  }
  std::size_t size() const { return count_.size(); }
  Vec3 centre(std::size_t id) const {
    return Vec3{sum_[3 * id], sum_[3 * id + 1], sum_[3 * id + 2]} / static_cast<double>(count_[id]);
  }

private:
  Vec3 lo_;
  double cell_;
  std::unordered_map<std::uint64_t, std::uint32_t> ids_;
  std::vector<double> sum_;
  std::vector<std::uint32_t> count_;
};

// Each vertex's cluster: in memory while a quarter of the budget holds them (4 bytes a
// vertex), else in a temporary file mapped read-only, which the kernel pages (its
// resident pages are clean, dropped under pressure): the simplification stays out of
// core for any vertex count.
class VertexClusters {
public:
  VertexClusters(std::uint64_t vertices, std::uint64_t memory, const TempDir& tmp)
      : path_(tmp.file("vertex-clusters")), in_file_(vertices * 4 > memory / 4) {
    if (in_file_) writer_.open(path_, std::size_t(1) << 20);
  }
  ~VertexClusters() {
    if (map_) ::munmap(map_, static_cast<std::size_t>(n_) * 4);
  }
  VertexClusters(const VertexClusters&) = delete;
  VertexClusters& operator=(const VertexClusters&) = delete;

  void push(std::uint32_t c) {
    if (in_file_) writer_.push(c);
    else mem_.push_back(c);
    ++n_;
  }
  // After the last push.
  void finish() {
    if (!in_file_) return;
    writer_.close();
    if (n_ == 0) return;
    const int fd = open_for_read(path_);
    void* p = ::mmap(nullptr, static_cast<std::size_t>(n_) * 4, PROT_READ, MAP_SHARED, fd, 0);
    ::close(fd);
    if (p == MAP_FAILED) throw IoError(path_ + ": cannot map the vertices' clusters");
    map_ = static_cast<std::uint32_t*>(p);
  }
  std::uint32_t at(std::uint64_t v) const {
    if (v >= n_) throw InternalError("a face names vertex " + std::to_string(v) + " of " + std::to_string(n_));
    return in_file_ ? map_[v] : mem_[v];
  }

private:
  std::string path_;
  bool in_file_;
  std::uint64_t n_ = 0;
  std::vector<std::uint32_t> mem_;
  RecordWriter<std::uint32_t> writer_;
  std::uint32_t* map_ = nullptr;
};

HtmlMesh clustered(const RunFile& run, const MeshStats& stats, Side side, const std::string& mesh, double cell,
                   std::uint64_t memory, const std::string& tmp_dir, const Control& ctl) {
  Clusters cl(stats, cell);
  TempDir tmp(tmp_dir, "metro-html");
  // Pass 1: each vertex to its cluster; the faces, as clusters, to a file in face order
  // (a face may name a vertex read after it).
  VertexClusters vcluster(stats.vertices, memory, tmp);
  RecordWriter<Face> faces(tmp.file("faces"), std::size_t(1) << 20);
  std::uint64_t nf = 0;
  bool soup = false;  // (then the faces written are clusters already)
  {
    auto reader = open_mesh(mesh);
    soup = reader->soup();
    MeshChunk chunk;
    ctl.begin("html: clustering " + mesh, reader->bytes_total(), "bytes");
    while (reader->next(chunk, kReadChunk)) {
      for (const Vec3& p : chunk.vertices) vcluster.push(cl.add(p));
      for (const Face& f : chunk.faces) faces.push(f);
      for (const Triangle& t : chunk.soup) faces.push({cl.add(t[0]), cl.add(t[1]), cl.add(t[2])});  // welded by cells
      nf += chunk.faces.size() + chunk.soup.size();
      check_pivot_faces(mesh, nf, stats.faces, false);
      ctl.update(reader->bytes_read());
      ctl.check();
    }
    ctl.end();
  }
  faces.close();
  vcluster.finish();
  check_pivot_faces(mesh, nf, stats.faces, true);
  // Pass 2: the faces in order with their rows: each cluster's worst error; the faces over
  // three clusters, once.
  HtmlMesh m;
  m.error.assign(cl.size(), kNone);
  std::unordered_set<Triple, TripleHash> kept;
  {
    RecordReader<Face> fr(tmp.file("faces"), std::size_t(1) << 20);
    std::vector<double> s, w, mx;
    std::vector<std::uint32_t> c;
    std::uint64_t f = 0;
    for_each_row_block(nf, [&](std::uint64_t first, std::size_t n) {
      run.read_faces(side, first, n, s, w, mx, c);
      for (std::size_t i = 0; i < n; ++i, ++f) {
        Face face;
        if (!fr.next(face)) throw IoError(tmp.file("faces") + ": ended early");
        std::uint32_t q[3];
        for (int k = 0; k < 3; ++k) q[k] = soup ? face[k] : vcluster.at(face[k]);
        const bool valued = c[i] > 0 || mx[i] > 0;
        for (int k = 0; k < 3 && valued; ++k)
          if (!(m.error[q[k]] >= static_cast<float>(mx[i]))) m.error[q[k]] = static_cast<float>(mx[i]);
        if (q[0] == q[1] || q[1] == q[2] || q[0] == q[2]) continue;
        // Once, whatever the rotation (orientation kept from the first).
        const int r = q[0] < q[1] ? (q[0] < q[2] ? 0 : 2) : (q[1] < q[2] ? 1 : 2);
        const Triple t{q[r], q[(r + 1) % 3], q[(r + 2) % 3]};
        if (kept.insert(t).second) m.index.insert(m.index.end(), {t.a, t.b, t.c});
      }
    });
  }
  // The signed error: the sample of largest |e| in each cluster's cell.
  m.signed_error.assign(cl.size(), kNone);
  for_each_sample_block(run, side, Column::position | Column::distance, [&](const SampleColumns& cols, std::size_t n) {
    for (std::size_t i = 0; i < n; ++i) {
      const Vec3 p{cols.position[3 * i], cols.position[3 * i + 1], cols.position[3 * i + 2]};
      const std::int64_t id = cl.of(p, false);
      if (id < 0) continue;
      const auto e = static_cast<float>(cols.distance[i]);
      float& best = m.signed_error[static_cast<std::size_t>(id)];
      if (!(std::fabs(best) >= std::fabs(e))) best = e;
    }
  });
  m.positions.resize(3 * cl.size());
  for (std::size_t id = 0; id < cl.size(); ++id) {
    const Vec3 p = cl.centre(id);
    for (int k = 0; k < 3; ++k) m.positions[3 * id + k] = static_cast<float>(p[k]);
  }
  m.source_faces = nf;
  m.source_vertices = stats.vertices;
  m.simplified = true;
  m.cell = cell;
  return m;
}

}  // namespace

HtmlMesh html_mesh(const RunFile& run, const RunSummary& sum, Side side, const std::string& mesh, std::uint64_t max_faces,
                   std::uint64_t memory, const std::string& tmp_dir, const Control& ctl) {
  const MeshStats& stats = side == Side::forward ? sum.a : sum.b;
  if (stats.faces <= max_faces) return whole(run, stats, side, mesh, ctl);
  // About max_faces / 2 clusters on a surface of this area: cells of side s hold about
  // 2 area / s^2 of them (a surface crosses a cell's cube at an angle); grown until the
  // faces fit, and never so small that a box side holds 2^21 cells.
  const double target = std::max<double>(1, static_cast<double>(max_faces) / 2);
  const Vec3 ext = stats.bbox.hi - stats.bbox.lo;
  const double widest = std::max({ext.x, ext.y, ext.z, 1e-300});
  double cell = std::max(std::sqrt(2 * stats.area / target), widest / 2e6);
  for (int attempt = 0;; ++attempt) {
    HtmlMesh m = clustered(run, stats, side, mesh, cell, memory, tmp_dir, ctl);
    const double faces = static_cast<double>(m.index.size() / 3);
    if (faces <= static_cast<double>(max_faces) || attempt == 5) return m;
    cell *= std::sqrt(faces / static_cast<double>(max_faces)) * 1.05;
  }
}

}  // namespace metro::detail
