// Reading a run file: its state, samples, chunks, faces, histogram and summary.

#include <algorithm>

#include "run/run_file_impl.h"

namespace metro {

bool RunFile::complete() const { return impl_->state[st_complete] != 0; }
bool RunFile::side_done(Side side) const { return impl_->state[st_side_done + static_cast<int>(side)] != 0; }
std::uint64_t RunFile::committed(Side side) const {
  return static_cast<std::uint64_t>(impl_->state[st_committed + static_cast<int>(side)]);
}
std::uint64_t RunFile::samples(Side side) const {
  return static_cast<std::uint64_t>(impl_->state[st_samples + static_cast<int>(side)]);
}

SideAccumulator RunFile::chunk_accumulator(Side side, std::uint64_t chunk) const {
  const int s = static_cast<int>(side);
  std::array<std::int64_t, SideAccumulator::kStateWords> st;
  impl_->read_rows(impl_->dataset(s, "chunks/accumulator"), H5T_NATIVE_INT64, chunk, 1, SideAccumulator::kStateWords, st.data());
  return SideAccumulator::from_state(st);
}

SideAccumulator RunFile::committed_accumulator(Side side) const {
  SideAccumulator a;
  for (std::uint64_t k = 0; k < committed(side); ++k) a.merge(chunk_accumulator(side, k));
  return a;
}

void RunFile::read_samples(Side side, std::uint64_t first, std::size_t n, SampleColumns& out, ColumnSet what) const {
  const int s = static_cast<int>(side);
  const Impl& m = *impl_;
  if (what.has(Column::position)) {
    out.position.resize(3 * n);
    m.read_rows(m.dataset(s, "samples/position"), H5T_NATIVE_FLOAT, first, n, 3, out.position.data());
  }
  if (what.has(Column::distance)) {
    out.distance.resize(n);
    m.read_rows(m.dataset(s, "samples/distance"), H5T_NATIVE_DOUBLE, first, n, 0, out.distance.data());
  }
  if (what.has(Column::weight)) {
    out.weight.resize(n);
    m.read_rows(m.dataset(s, "samples/weight"), H5T_NATIVE_DOUBLE, first, n, 0, out.weight.data());
  }
  if (what.has(Column::face)) {
    out.face.resize(n);
    m.read_rows(m.dataset(s, "samples/face"), H5T_NATIVE_UINT64, first, n, 0, out.face.data());
  }
  if (what.has(Column::raster)) {
    out.raster.resize(2 * n);
    m.read_rows(m.dataset(s, "samples/raster"), H5T_NATIVE_INT32, first, n, 2, out.raster.data());
  }
}

std::vector<RunFile::ChunkInfo> RunFile::chunks(Side side) const {
  const int s = static_cast<int>(side);
  const Impl& m = *impl_;
  const std::uint64_t n = committed(side_of(s));
  std::vector<std::uint64_t> rows(2 * n);
  std::vector<double> bounds(6 * n);
  m.read_rows(m.dataset(s, "chunks/samples"), H5T_NATIVE_UINT64, 0, n, 2, rows.data());
  m.read_rows(m.dataset(s, "chunks/bounds"), H5T_NATIVE_DOUBLE, 0, n, 6, bounds.data());
  std::vector<ChunkInfo> out(n);
  for (std::uint64_t k = 0; k < n; ++k) {
    out[k].first_sample = rows[2 * k];
    out[k].samples = rows[2 * k + 1];
    for (int i = 0; i < 6; ++i) out[k].bounds[i] = bounds[6 * k + i];
  }
  return out;
}

void RunFile::read_faces(Side side, std::uint64_t first, std::size_t n, std::vector<double>& sum, std::vector<double>& weight,
                         std::vector<double>& max, std::vector<std::uint32_t>& count) const {
  const int s = static_cast<int>(side);
  const Impl& m = *impl_;
  sum.resize(n);
  weight.resize(n);
  max.resize(n);
  count.resize(n);
  m.read_rows(m.side[s].faces_sum, H5T_NATIVE_DOUBLE, first, n, 0, sum.data());
  m.read_rows(m.side[s].faces_weight, H5T_NATIVE_DOUBLE, first, n, 0, weight.data());
  m.read_rows(m.side[s].faces_max, H5T_NATIVE_DOUBLE, first, n, 0, max.data());
  m.read_rows(m.side[s].faces_count, H5T_NATIVE_UINT32, first, n, 0, count.data());
}

bool RunFile::read_face_upper(Side side, std::uint64_t first, std::size_t n, std::vector<double>& upper) const {
  const Impl& m = *impl_;
  const Id& ds = m.side[static_cast<int>(side)].faces_upper;
  if (!ds.valid()) return false;
  upper.resize(n);
  m.read_rows(ds, H5T_NATIVE_DOUBLE, first, n, 0, upper.data());
  return true;
}

std::vector<double> RunFile::percentiles(Side side, const std::vector<PercentileSpec>& ps, std::size_t memory) const {
  const std::uint64_t n = samples(side);
  const SamplePass pass = [&](const std::function<void(const double*, const double*, std::size_t)>& visit) {
    SampleColumns b;
    for_each_row_block(n, [&](std::uint64_t first, std::size_t k) {
      read_samples(side, first, k, b, Column::distance | Column::weight);
      visit(b.distance.data(), b.weight.data(), k);
    });
  };
  return exact_percentiles(pass, ps, std::max<std::size_t>(memory / 32, kRunRowBlock));
}

BoundStats RunFile::committed_bounds(Side side) const {
  const int s = static_cast<int>(side);
  const Impl& m = *impl_;
  BoundStats b;
  const hid_t ds = m.dataset(s, "chunks/upper");
  if (ds < 0) return b;
  for (std::uint64_t k = 0; k < committed(side); ++k) {
    double st[BoundStats::kStateWords];
    m.read_rows(ds, H5T_NATIVE_DOUBLE, k, 1, BoundStats::kStateWords, st);
    b.merge(BoundStats::from_state(st));
  }
  return b;
}

std::optional<VertexMaxima> RunFile::stored_vertices(Side side) const {
  const Impl& m = *impl_;
  const int s = static_cast<int>(side);
  if (!m.side[s].vertices.valid()) return std::nullopt;
  double f[4];
  check(H5Dread(m.side[s].vertices, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, f), path_, "vertices");
  if (!(f[0] >= 0)) return std::nullopt;
  VertexMaxima vm;
  vm.evaluated = static_cast<std::uint64_t>(f[0]);
  for (int k = 0; k < 3; ++k) vm.max[k] = f[k + 1];
  return vm;
}

std::uint64_t RunFile::chunk_face_rows(Side side) const {
  return static_cast<std::uint64_t>(impl_->state[st_aggregates + static_cast<int>(side)]);
}

void RunFile::read_chunk_faces(Side side, std::uint64_t first, std::size_t n, std::vector<std::uint64_t>& face,
                               std::vector<double>& sum, std::vector<double>& weight, std::vector<double>& max,
                               std::vector<std::uint32_t>& count, std::vector<double>& upper) const {
  const int s = static_cast<int>(side);
  const Impl& m = *impl_;
  upper.assign(n, 0.0);
  if (m.dataset(s, "chunk_faces/upper") >= 0) m.read_rows(m.dataset(s, "chunk_faces/upper"), H5T_NATIVE_DOUBLE, first, n, 0, upper.data());
  face.resize(n);
  sum.resize(n);
  weight.resize(n);
  max.resize(n);
  count.resize(n);
  m.read_rows(m.dataset(s, "chunk_faces/face"), H5T_NATIVE_UINT64, first, n, 0, face.data());
  m.read_rows(m.dataset(s, "chunk_faces/sum"), H5T_NATIVE_DOUBLE, first, n, 0, sum.data());
  m.read_rows(m.dataset(s, "chunk_faces/weight"), H5T_NATIVE_DOUBLE, first, n, 0, weight.data());
  m.read_rows(m.dataset(s, "chunk_faces/max"), H5T_NATIVE_DOUBLE, first, n, 0, max.data());
  m.read_rows(m.dataset(s, "chunk_faces/count"), H5T_NATIVE_UINT32, first, n, 0, count.data());
}

Histogram RunFile::histogram(Side side) const {
  const int s = static_cast<int>(side);
  const Impl& m = *impl_;
  Histogram h;
  h.counts.resize(kHistogramBins);
  h.area.resize(kHistogramBins);
  std::vector<double> edges(kHistogramBins + 1);
  check(H5Dread(m.side[s].hist_counts, H5T_NATIVE_UINT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, h.counts.data()), path_, "histogram");
  check(H5Dread(m.side[s].hist_area, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, h.area.data()), path_, "histogram");
  check(H5Dread(m.side[s].hist_edges, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, edges.data()), path_, "histogram");
  h.lo = edges.front();
  h.hi = edges.back();
  return h;
}

RunSummary RunFile::summary() const {
  const Impl& m = *impl_;
  RunSummary r;
  Id root(H5Gopen2(m.file, "/", H5P_DEFAULT));
  r.identity = read_identity(root, path_);
  r.command_line = read_string_attr(root, "command_line", path_);
  r.version = read_string_attr(root, "metro_version", path_);
  {
    Id a(H5Gopen2(m.file, "/meshes/a", H5P_DEFAULT)), b(H5Gopen2(m.file, "/meshes/b", H5P_DEFAULT));
    r.a = MeshStats::deserialize(read_string_attr(a, "stats", path_));
    r.b = MeshStats::deserialize(read_string_attr(b, "stats", path_));
  }
  r.complete = complete();
  for (int s = 0; s < 2; ++s) {
    if (!m.side[s].present) continue;
    r.side_done[s] = side_done(side_of(s));
    r.chunks_committed[s] = committed(side_of(s));
    r.chunks_planned[s] = static_cast<std::uint64_t>(m.state[st_planned + s]);
    r.samples[s] = samples(side_of(s));
    r.h[s] = read_num_attr<double>(m.side[s].group, "lattice_spacing", path_);
    r.step[s] = read_num_attr<double>(m.side[s].group, "step", path_);
    r.accumulator[s] = committed_accumulator(side_of(s));
    if (r.side_done[s]) {
      double v[2];
      check(H5Dread(m.side[s].verify, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v), path_, "verify");
      if (v[0] >= 0) r.verify[s] = VerifyResult{static_cast<std::uint64_t>(v[0]), v[1]};
      if (m.side[s].small_faces.valid()) {
        double f[2];
        check(H5Dread(m.side[s].small_faces, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, f), path_, "small_faces");
        if (f[0] >= 0) r.small_faces[s] = SmallFaces{f[0], f[1]};
      }
      if ((r.vertices[s] = stored_vertices(side_of(s)))) r.accumulator[s].add_maxima(*r.vertices[s]);
      if (m.side[s].percentiles.valid()) {
        const std::vector<PercentileSpec> ps = default_percentiles();
        std::vector<double> pv(ps.size());
        check(H5Dread(m.side[s].percentiles, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, pv.data()), path_, "percentiles");
        r.percentiles[s] = labelled(ps, pv);
      }
    }
    if (r.identity.bounds()) {
      r.bounds[s] = committed_bounds(side_of(s));
      if (r.side_done[s]) r.accumulator[s].add_maxima(r.bounds[s]->max);
    }
  }
  return r;
}


}  // namespace metro
