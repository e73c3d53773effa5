// Reading a run file: its state, samples, chunks, faces, histogram and summary.

#include <algorithm>

#include "run/run_file_impl.h"

namespace metro {

bool RunFile::complete() const { return impl_->state[st_complete] != 0; }
bool RunFile::side_done(Side side) const { return impl_->state[st_side_done + static_cast<int>(side)] != 0; }
std::uint64_t RunFile::committed(Side side) const {
  return static_cast<std::uint64_t>(impl_->state[st_committed + static_cast<int>(side)]);
}
std::uint64_t RunFile::planned(Side side) const {
  return static_cast<std::uint64_t>(impl_->state[st_planned + static_cast<int>(side)]);
}
std::uint64_t RunFile::samples(Side side) const {
  return static_cast<std::uint64_t>(impl_->state[st_samples + static_cast<int>(side)]);
}

// The chunk table's rows come from Impl::table, read (and checked against their digests)
// when the file was opened, and kept up to date by commit().
SideAccumulator RunFile::chunk_accumulator(Side side, std::uint64_t chunk) const {
  const ChunkRow& row = impl_->table_row(static_cast<int>(side), chunk);
  SideAccumulator a = SideAccumulator::from_state(row.acc);
  if (row.has_apart) a.set_apart(ApartSums::from_state(row.apart));
  return a;
}

ChunkSamples RunFile::read_chunk(Side side, std::uint64_t k) const {
  const Impl& m = *impl_;
  const int s = static_cast<int>(side);
  const ChunkRow& row = m.table_row(s, k);
  m.verify_chunk(s, k);
  ChunkSamples c;
  c.side = side;
  c.index = k;
  m.read_sample_columns(s, row.samples[0], static_cast<std::size_t>(row.samples[1]), c.samples,
                        Column::position | Column::distance | Column::face | Column::weight | Column::raster |
                            Column::flag);
  m.read_face_columns(s, row.faces[0], static_cast<std::size_t>(row.faces[1]), c.faces.face, c.faces.sum,
                      c.faces.weight, c.faces.max, c.faces.count, c.faces.upper);
  c.accumulator = chunk_accumulator(side, k);
  c.certified = BoundStats::from_state(row.certified);
  // (The table's 0, 0, 0, -1, -1, -1 of a chunk without samples is the empty box.)
  if (row.bounds[0] <= row.bounds[3]) {
    c.bounds.lo = {row.bounds[0], row.bounds[1], row.bounds[2]};
    c.bounds.hi = {row.bounds[3], row.bounds[4], row.bounds[5]};
  }
  return c;
}

SideAccumulator RunFile::committed_accumulator(Side side, std::uint64_t chunks) const {
  SideAccumulator a;
  for (std::uint64_t k = 0, n = std::min(chunks, committed(side)); k < n; ++k) a.merge(chunk_accumulator(side, k));
  return a;
}

std::vector<ChunkRow> RunFile::Impl::chunk_rows(int s, std::uint64_t n) const {
  std::vector<std::uint64_t> samples(2 * n), faces(2 * n);
  std::vector<double> bounds(6 * n), certified(BoundStats::kStateWords * n, 0.0);
  std::vector<std::int64_t> acc(SideAccumulator::kStateWords * n);
  read_rows(dataset(s, "chunks/samples"), H5T_NATIVE_UINT64, 0, n, 2, samples.data());
  read_rows(dataset(s, "chunks/faces"), H5T_NATIVE_UINT64, 0, n, 2, faces.data());
  read_rows(dataset(s, "chunks/bounds"), H5T_NATIVE_DOUBLE, 0, n, 6, bounds.data());
  read_rows(dataset(s, "chunks/accumulator"), H5T_NATIVE_INT64, 0, n, SideAccumulator::kStateWords, acc.data());
  if (dataset(s, "chunks/upper") >= 0)
    read_rows(dataset(s, "chunks/upper"), H5T_NATIVE_DOUBLE, 0, n, BoundStats::kStateWords, certified.data());
  const bool filtered = dataset(s, "chunks/apart") >= 0;
  std::vector<std::int64_t> apart(filtered ? ApartSums::kStateWords * n : 0);
  if (filtered) read_rows(dataset(s, "chunks/apart"), H5T_NATIVE_INT64, 0, n, ApartSums::kStateWords, apart.data());
  std::vector<ChunkRow> rows(n);
  for (std::uint64_t k = 0; k < n; ++k) {
    ChunkRow& r = rows[k];
    for (int j = 0; j < 2; ++j) r.samples[j] = samples[2 * k + j], r.faces[j] = faces[2 * k + j];
    for (int j = 0; j < 6; ++j) r.bounds[j] = bounds[6 * k + j];
    for (int j = 0; j < SideAccumulator::kStateWords; ++j) r.acc[j] = acc[SideAccumulator::kStateWords * k + j];
    for (int j = 0; j < BoundStats::kStateWords; ++j) r.certified[j] = certified[BoundStats::kStateWords * k + j];
    r.has_apart = filtered;
    for (int j = 0; filtered && j < ApartSums::kStateWords; ++j) r.apart[j] = apart[ApartSums::kStateWords * k + j];
  }
  return rows;
}

void RunFile::Impl::verify_structure() {
  auto bad = [&](int s, const std::string& what) { damaged(std::string(side_name(s)) + ": " + what); };
  bool all_done = true;
  for (int s = 0; s < 2; ++s) {
    verified[s].clear();
    table[s].clear();
    if (!side[s].present) continue;
    const std::int64_t committed = state[st_committed + s], planned = state[st_planned + s];
    const std::int64_t samples = state[st_samples + s], faces = state[st_aggregates + s];
    if (committed < 0 || planned < 0 || samples < 0 || faces < 0 || (planned > 0 && committed > planned) ||
        (planned == 0 && committed > 0))
      bad(s, "the commit marker's counts are impossible");
    const auto n = static_cast<std::uint64_t>(committed);
    if (n > rows(dataset(s, "chunks/samples")) || n > rows(dataset(s, "chunks/accumulator")) ||
        (dataset(s, "chunks/apart") >= 0 && n > rows(dataset(s, "chunks/apart"))))
      bad(s, "the commit marker counts more chunks than the chunk table holds");
    const bool done = state[st_side_done + s] != 0;
    if (done && (planned == 0 || committed != planned)) bad(s, "marked done with chunks missing");
    all_done &= done;
    table[s] = chunk_rows(s, n);
    const std::vector<ChunkRow>& rows_ = table[s];
    const hid_t digests = dataset(s, "chunks/digest");
    std::vector<std::uint64_t> dg(2 * n);
    if (digests >= 0) read_rows(digests, H5T_NATIVE_UINT64, 0, n, 2, dg.data());
    std::uint64_t at_sample = 0, at_face = 0;
    for (std::uint64_t k = 0; k < n; ++k) {
      const ChunkRow& r = rows_[k];
      if (digests >= 0 && dg[2 * k + 1] != r.digest(k))
        bad(s, "chunk " + std::to_string(k) + ": its row of the chunk table does not match its digest");
      if (r.samples[0] != at_sample || r.faces[0] != at_face || r.samples[1] > (std::uint64_t(1) << 48) ||
          r.faces[1] > (std::uint64_t(1) << 48))
        bad(s, "chunk " + std::to_string(k) + ": its rows do not follow the previous chunk's");
      at_sample += r.samples[1];
      at_face += r.faces[1];
    }
    if (at_sample != static_cast<std::uint64_t>(samples) || at_face != static_cast<std::uint64_t>(faces))
      bad(s, "the commit marker counts " + std::to_string(samples) + " samples and " + std::to_string(faces) +
                 " face rows, the committed chunks " + std::to_string(at_sample) + " and " + std::to_string(at_face));
    if (at_sample > rows(dataset(s, "samples/distance")) || at_face > rows(dataset(s, "chunk_faces/face")) ||
        (dataset(s, "samples/flag") >= 0 && at_sample > rows(dataset(s, "samples/flag"))))
      bad(s, "the committed rows run past their datasets' end");
    verified[s].assign(n, digests >= 0 ? 0 : 1);  // (run files before 0.4 carry no digests)
  }
  if (state[st_complete] != 0 && !all_done) damaged("marked complete while a side is not done");
}

void RunFile::Impl::verify_chunk(int s, std::uint64_t k, bool keep) const {
  if (k >= verified[s].size() || verified[s][k]) return;
  if (keep) drop_kept();  // (one chunk's columns held at a time)
  const ChunkRow& r = table[s][k];
  SampleColumns c;
  FaceColumns f;
  read_sample_columns(s, r.samples[0], r.samples[1], c,
                      Column::position | Column::distance | Column::face | Column::weight | Column::raster |
                          Column::flag);
  read_face_columns(s, r.faces[0], r.faces[1], f.face, f.sum, f.weight, f.max, f.count, f.upper);
  std::uint64_t dg[2];
  read_rows(dataset(s, "chunks/digest"), H5T_NATIVE_UINT64, k, 1, 2, dg);
  if (dg[0] != chunk_data_digest(k, c, f))
    damaged(std::string(side_name(s)) + ": chunk " + std::to_string(k) + ": its rows do not match its digest");
  verified[s][k] = 1;
  if (keep) {
    kept = std::move(c);
    kept_side = s;
    kept_first = r.samples[0];
  }
}

bool RunFile::Impl::read_kept(int s, std::uint64_t first, std::size_t n, SampleColumns& out, ColumnSet what) const {
  if (kept_side != s || first < kept_first || first + n > kept_first + kept.size()) {
    // A reader past the kept chunk (they read forward), or on the other side, will not
    // come back to it soon.
    if (kept_side >= 0 && (kept_side != s || first >= kept_first + kept.size())) drop_kept();
    return false;
  }
  const std::size_t at = static_cast<std::size_t>(first - kept_first);
  auto take = [&](auto& to, const auto& from, std::size_t per) {
    to.assign(from.begin() + static_cast<std::ptrdiff_t>(per * at), from.begin() + static_cast<std::ptrdiff_t>(per * (at + n)));
  };
  if (what.has(Column::position)) take(out.position, kept.position, 3);
  if (what.has(Column::distance)) take(out.distance, kept.distance, 1);
  if (what.has(Column::weight)) take(out.weight, kept.weight, 1);
  if (what.has(Column::face)) take(out.face, kept.face, 1);
  if (what.has(Column::raster)) take(out.raster, kept.raster, 2);
  if (what.has(Column::flag)) {
    if (kept.flag.empty()) out.flag.clear();  // (a run without flags)
    else take(out.flag, kept.flag, 1);
  }
  if (first + n == kept_first + kept.size()) drop_kept();  // its last rows read: let it go
  return true;
}

void RunFile::Impl::verify_report() const {
  if (!report_digest_ds.valid() || state[st_complete] == 0) return;
  std::vector<char> text(rows(report_ds));
  read_rows(report_ds, H5T_NATIVE_UINT8, 0, text.size(), 0, text.data());
  std::uint64_t d = 0;
  read_rows(report_digest_ds, H5T_NATIVE_UINT64, 0, 1, 0, &d);
  if (d != report_digest(std::string(text.begin(), text.end()))) damaged("/run/report does not match its digest");
}

void RunFile::Impl::verify_face_blocks(int s, std::uint64_t first, std::uint64_t n) const {
  const SideSets& sd = side[s];
  if (n == 0 || sd.faces_verified.empty() || state[st_side_done + s] == 0) return;
  std::vector<double> sum, weight, max, upper;
  std::vector<std::uint32_t> count;
  for (std::uint64_t b = first / kRunRowBlock; b * kRunRowBlock < first + n && b < sd.faces_verified.size(); ++b) {
    if (sd.faces_verified[b]) continue;
    const std::uint64_t f0 = b * kRunRowBlock;
    const std::size_t m = static_cast<std::size_t>(std::min<std::uint64_t>(kRunRowBlock, sd.faces - f0));
    sum.resize(m);
    weight.resize(m);
    max.resize(m);
    count.resize(m);
    upper.resize(sd.faces_upper.valid() ? m : 0);
    read_rows(sd.faces_sum, H5T_NATIVE_DOUBLE, f0, m, 0, sum.data());
    read_rows(sd.faces_weight, H5T_NATIVE_DOUBLE, f0, m, 0, weight.data());
    read_rows(sd.faces_max, H5T_NATIVE_DOUBLE, f0, m, 0, max.data());
    read_rows(sd.faces_count, H5T_NATIVE_UINT32, f0, m, 0, count.data());
    if (sd.faces_upper.valid()) read_rows(sd.faces_upper, H5T_NATIVE_DOUBLE, f0, m, 0, upper.data());
    std::uint64_t d = 0;
    read_rows(sd.faces_digest, H5T_NATIVE_UINT64, b, 1, 0, &d);
    if (d != faces_block_digest(s, b, m, sum.data(), weight.data(), max.data(), count.data(),
                                sd.faces_upper.valid() ? upper.data() : nullptr))
      damaged(std::string(side_name(s)) + ": faces " + std::to_string(f0) + " to " + std::to_string(f0 + m - 1) +
              " do not match their digest");
    sd.faces_verified[b] = 1;
  }
}

void RunFile::Impl::verify_rows(int s, bool samples, std::uint64_t first, std::uint64_t n, bool keep) const {
  if (n == 0 || std::all_of(verified[s].begin(), verified[s].end(), [](std::uint8_t v) { return v != 0; })) return;
  for (std::uint64_t k = 0; k < table[s].size(); ++k) {
    const std::uint64_t* r = samples ? table[s][k].samples : table[s][k].faces;
    if (r[0] < first + n && first < r[0] + r[1]) verify_chunk(s, k, keep);
  }
}

void RunFile::Impl::read_sample_columns(int s, std::uint64_t first, std::size_t n, SampleColumns& out, ColumnSet what) const {
  if (what.has(Column::position)) {
    out.position.resize(3 * n);
    read_rows(dataset(s, "samples/position"), H5T_NATIVE_FLOAT, first, n, 3, out.position.data());
  }
  if (what.has(Column::distance)) {
    out.distance.resize(n);
    read_rows(dataset(s, "samples/distance"), H5T_NATIVE_DOUBLE, first, n, 0, out.distance.data());
  }
  if (what.has(Column::weight)) {
    out.weight.resize(n);
    read_rows(dataset(s, "samples/weight"), H5T_NATIVE_DOUBLE, first, n, 0, out.weight.data());
  }
  if (what.has(Column::face)) {
    out.face.resize(n);
    read_rows(dataset(s, "samples/face"), H5T_NATIVE_UINT64, first, n, 0, out.face.data());
  }
  if (what.has(Column::raster)) {
    out.raster.resize(2 * n);
    read_rows(dataset(s, "samples/raster"), H5T_NATIVE_INT32, first, n, 2, out.raster.data());
  }
  // A run that counts no sample apart has no flags: none of its samples is flagged (and
  // its chunks' digests hold none).
  if (what.has(Column::flag) && dataset(s, "samples/flag") >= 0) {
    out.flag.resize(n);
    read_rows(dataset(s, "samples/flag"), H5T_NATIVE_UINT8, first, n, 0, out.flag.data());
  } else if (what.has(Column::flag)) {
    out.flag.clear();
  }
}

void RunFile::Impl::read_face_columns(int s, std::uint64_t first, std::size_t n, std::vector<std::uint64_t>& face,
                                      std::vector<double>& sum, std::vector<double>& weight, std::vector<double>& max,
                                      std::vector<std::uint32_t>& count, std::vector<double>& upper) const {
  upper.assign(n, 0.0);
  if (dataset(s, "chunk_faces/upper") >= 0) read_rows(dataset(s, "chunk_faces/upper"), H5T_NATIVE_DOUBLE, first, n, 0, upper.data());
  face.resize(n);
  sum.resize(n);
  weight.resize(n);
  max.resize(n);
  count.resize(n);
  read_rows(dataset(s, "chunk_faces/face"), H5T_NATIVE_UINT64, first, n, 0, face.data());
  read_rows(dataset(s, "chunk_faces/sum"), H5T_NATIVE_DOUBLE, first, n, 0, sum.data());
  read_rows(dataset(s, "chunk_faces/weight"), H5T_NATIVE_DOUBLE, first, n, 0, weight.data());
  read_rows(dataset(s, "chunk_faces/max"), H5T_NATIVE_DOUBLE, first, n, 0, max.data());
  read_rows(dataset(s, "chunk_faces/count"), H5T_NATIVE_UINT32, first, n, 0, count.data());
}

void RunFile::read_samples(Side side, std::uint64_t first, std::size_t n, SampleColumns& out, ColumnSet what) const {
  const int s = static_cast<int>(side);
  impl_->verify_rows(s, true, first, n, true);
  if (!impl_->read_kept(s, first, n, out, what)) impl_->read_sample_columns(s, first, n, out, what);
}

std::vector<RunFile::ChunkInfo> RunFile::chunks(Side side) const {
  const int s = static_cast<int>(side);
  const std::uint64_t n = committed(side_of(s));
  std::vector<ChunkInfo> out(n);
  for (std::uint64_t k = 0; k < n; ++k) {
    const ChunkRow& r = impl_->table_row(s, k);
    out[k].first_sample = r.samples[0];
    out[k].samples = r.samples[1];
    for (int i = 0; i < 6; ++i) out[k].bounds[i] = r.bounds[i];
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
  m.verify_face_blocks(s, first, n);
  m.read_rows(m.side[s].faces_sum, H5T_NATIVE_DOUBLE, first, n, 0, sum.data());
  m.read_rows(m.side[s].faces_weight, H5T_NATIVE_DOUBLE, first, n, 0, weight.data());
  m.read_rows(m.side[s].faces_max, H5T_NATIVE_DOUBLE, first, n, 0, max.data());
  m.read_rows(m.side[s].faces_count, H5T_NATIVE_UINT32, first, n, 0, count.data());
}

bool RunFile::read_face_upper(Side side, std::uint64_t first, std::size_t n, std::vector<double>& upper) const {
  const Impl& m = *impl_;
  const Id& ds = m.side[static_cast<int>(side)].faces_upper;
  if (!ds.valid()) return false;
  m.verify_face_blocks(static_cast<int>(side), first, n);
  upper.resize(n);
  m.read_rows(ds, H5T_NATIVE_DOUBLE, first, n, 0, upper.data());
  return true;
}

std::vector<double> RunFile::percentiles(Side side, const std::vector<PercentileSpec>& ps, std::size_t memory) const {
  const std::uint64_t n = samples(side);
  const std::size_t gather = std::max<std::size_t>(memory / 32, kRunRowBlock);  // (16 bytes a sample: half of memory)
  // Each block of the samples of the figures (the included ones), read from the file.
  auto read_all = [&](const std::function<void(const double*, const double*, std::size_t)>& visit) {
    SampleColumns b;
    for_each_row_block(n, [&](std::uint64_t first, std::size_t k) {
      read_samples(side, first, k, b, Column::distance | Column::weight | Column::flag);
      visit(b.distance.data(), b.weight.data(), keep_included(b, k, 0));
    });
  };
  // Within the other half of memory, the errors and weights are read (and inflated) once
  // and the passes go over them in memory; beyond it, every pass reads the file.
  if (n * 16 > memory / 2) return exact_percentiles(read_all, ps, gather);
  std::vector<double> e, w;
  e.reserve(static_cast<std::size_t>(n));
  w.reserve(static_cast<std::size_t>(n));
  read_all([&](const double* pe, const double* pw, std::size_t k) {
    e.insert(e.end(), pe, pe + k);
    w.insert(w.end(), pw, pw + k);
  });
  const SamplePass in_memory = [&](const std::function<void(const double*, const double*, std::size_t)>& visit) {
    for (std::size_t i = 0; i < e.size(); i += kRunRowBlock) visit(e.data() + i, w.data() + i, std::min(kRunRowBlock, e.size() - i));
  };
  return exact_percentiles(in_memory, ps, gather);
}

BoundStats RunFile::committed_bounds(Side side, std::uint64_t chunks) const {
  const int s = static_cast<int>(side);
  BoundStats b;
  if (impl_->dataset(s, "chunks/upper") < 0) return b;
  for (std::uint64_t k = 0, n = std::min(chunks, committed(side)); k < n; ++k) b.merge(BoundStats::from_state(impl_->table_row(s, k).certified));
  return b;
}

std::optional<VertexMaxima> RunFile::stored_vertices(Side side) const {
  const Impl& m = *impl_;
  const int s = static_cast<int>(side);
  if (!m.side[s].vertices.valid()) return std::nullopt;
  double f[4];
  impl_->read_ok(H5Dread(m.side[s].vertices, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, f), "vertices");
  if (!(f[0] >= 0)) return std::nullopt;
  m.check_finish_digest(s, fd_vertices, finish_digest(s, fd_vertices, f, sizeof f), "vertices");
  VertexMaxima vm;
  vm.evaluated = m.count_of(f[0], "vertices");
  for (int k = 0; k < 3; ++k) vm.max[k] = f[k + 1];
  return vm;
}

std::optional<FeatureStats> RunFile::stored_features(Side side) const {
  const Impl& m = *impl_;
  const int s = static_cast<int>(side);
  if (!m.side[s].features.valid()) return std::nullopt;
  double w[FeatureStats::kWords];
  m.read_ok(H5Dread(m.side[s].features, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, w), "feature_edges");
  if (w[0] < 0) return std::nullopt;  // not written yet
  std::uint64_t d[2];
  m.read_rows(m.side[s].feature_digest, H5T_NATIVE_UINT64, 0, 2, 0, d);
  const FeatureStats f = FeatureStats::from_words(w);
  if (d[1] != finish_digest(s, kFinishDigests, w, sizeof w) ||
      f.samples != Impl::rows(m.dataset(s, "feature_samples/distance")) || d[0] != m.feature_rows_digest(s, f.samples))
    m.damaged(std::string(side_name(s)) + ": the feature edges do not match their digest");
  return f;
}

std::uint64_t RunFile::chunk_face_rows(Side side) const {
  return static_cast<std::uint64_t>(impl_->state[st_aggregates + static_cast<int>(side)]);
}

void RunFile::read_chunk_faces(Side side, std::uint64_t first, std::size_t n, std::vector<std::uint64_t>& face,
                               std::vector<double>& sum, std::vector<double>& weight, std::vector<double>& max,
                               std::vector<std::uint32_t>& count, std::vector<double>& upper) const {
  const int s = static_cast<int>(side);
  impl_->verify_rows(s, false, first, n);
  impl_->read_face_columns(s, first, n, face, sum, weight, max, count, upper);
}

Histogram RunFile::histogram(Side side) const {
  const int s = static_cast<int>(side);
  const Impl& m = *impl_;
  Histogram h;
  h.counts.resize(kHistogramBins);
  h.area.resize(kHistogramBins);
  std::vector<double> edges(kHistogramBins + 1);
  impl_->read_ok(H5Dread(m.side[s].hist_counts, H5T_NATIVE_UINT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, h.counts.data()), "histogram");
  impl_->read_ok(H5Dread(m.side[s].hist_area, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, h.area.data()), "histogram");
  impl_->read_ok(H5Dread(m.side[s].hist_edges, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, edges.data()), "histogram");
  if (side_done(side)) m.check_finish_digest(s, fd_histogram, histogram_digest(s, h.counts, h.area, edges), "the histogram");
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
      impl_->read_ok(H5Dread(m.side[s].verify, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v), "verify");
      m.check_finish_digest(s, fd_verify, finish_digest(s, fd_verify, v, sizeof v), "verify");
      (void)histogram(side_of(s));  // (what outside scripts read: checked against its digest)
      if (v[0] >= 0) r.verify[s] = VerifyResult{m.count_of(v[0], "verify"), v[1]};
      if (m.side[s].small_faces.valid()) {
        double f[2];
        impl_->read_ok(H5Dread(m.side[s].small_faces, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, f), "small_faces");
        m.check_finish_digest(s, fd_small_faces, finish_digest(s, fd_small_faces, f, sizeof f), "small_faces");
        if (f[0] >= 0) r.small_faces[s] = SmallFaces{f[0], f[1]};
      }
      if ((r.vertices[s] = stored_vertices(side_of(s)))) r.accumulator[s].add_maxima(*r.vertices[s]);
      r.features[s] = stored_features(side_of(s));
      if (m.side[s].percentiles.valid()) {
        const std::vector<PercentileSpec> ps = default_percentiles();
        std::vector<double> pv(ps.size());
        impl_->read_ok(H5Dread(m.side[s].percentiles, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, pv.data()), "percentiles");
        m.check_finish_digest(s, fd_percentiles, finish_digest(s, fd_percentiles, pv.data(), pv.size() * sizeof(double)),
                              "percentiles");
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
