// The HDF5 run file (docs/hdf5.md): creating, resuming and committing it. With
// run_file_read.cpp and run_file_impl.h, the only files that use HDF5's API.

#include "metro/run/run_file.h"

#include <hdf5.h>
#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <utility>
#include <fcntl.h>
#include <unistd.h>

#include "metro/accumulate/exact_sum.h"
#include "metro/accumulate/histogram.h"
#include "metro/core/error.h"
#include "metro/ingest/external_sort.h"
#include "metro/core/temp_dir.h"
#include "metro/core/version.h"

#include "run/run_file_impl.h"

namespace metro {

namespace {

// Before any other HDF5 call, once for the process (here, not in the shared header, so that
// it runs once): no error stack printed, and nothing flushed by an atexit handler — a run
// file whose writes failed must stay as its last commit left it.
struct Quiet {
  Quiet() {
    H5dont_atexit();
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  }
};
const Quiet quiet_hdf5;

}  // namespace

// ---------------------------------------------------------------------------------------
// Identity

std::string RunIdentity::difference(const RunIdentity& o) const {
  auto d = [](const char* what, const std::string& a, const std::string& b) {
    return a == b ? std::string() : std::string(what) + " (" + a + " in the run file, " + b + " now)";
  };
  auto num = [](double v) {
    char b[40];
    std::snprintf(b, sizeof b, "%.17g", v);
    return std::string(b);
  };
  // (Run files before 0.5 hold the paths as given: relative ones are taken from here.)
  auto path = [&](const char* what, const std::string& a, const std::string& b) {
    return absolute_path(a) == b ? std::string() : d(what, a, b);
  };
  for (const std::string& s :
       {path("the first mesh", mesh_a, o.mesh_a), path("the second mesh", mesh_b, o.mesh_b),
        d("the first mesh's size", std::to_string(size_a), std::to_string(o.size_a)),
        d("the second mesh's size", std::to_string(size_b), std::to_string(o.size_b)),
        d("the first mesh's modification time", std::to_string(mtime_a), std::to_string(o.mtime_a)),
        d("the second mesh's modification time", std::to_string(mtime_b), std::to_string(o.mtime_b)),
        d("the step", num(step), num(o.step)),
        d("the sample count", std::to_string(samples), std::to_string(o.samples)),
        d("the sampling", montecarlo ? "montecarlo" : "scan conversion",
          o.montecarlo ? "montecarlo" : "scan conversion"),
        d("-s", symmetric ? "on" : "off", o.symmetric ? "on" : "off"),
        d("the seed", std::to_string(seed), std::to_string(o.seed)), d("--sign-from", sign_from, o.sign_from),
        d("the crease angle", num(crease_angle), num(o.crease_angle)),
        d("--grid-max-edge", num(grid_max_edge), num(o.grid_max_edge)),
        d("the first mesh's transform", transform_a.empty() ? "none" : transform_a,
          o.transform_a.empty() ? "none" : o.transform_a),
        d("the second mesh's transform", transform_b.empty() ? "none" : transform_b,
          o.transform_b.empty() ? "none" : o.transform_b),
        d("--verify", std::to_string(verify), std::to_string(o.verify)),
        d("the bound tolerance", bounds() ? num(bound_tolerance) : "none (--no-bounds)",
          o.bounds() ? num(o.bound_tolerance) : "none (--no-bounds)"),
        d("--max-distance", max_distance.empty() ? "none" : max_distance,
          o.max_distance.empty() ? "none" : o.max_distance),
        d("--ignore-boundary", ignore_boundary ? "on" : "off", o.ignore_boundary ? "on" : "off"),
        d("--feature-edges", feature_edges ? "on" : "off", o.feature_edges ? "on" : "off")}) {
    if (!s.empty()) return s;
  }
  return "";
}


RunFile::RunFile(std::string path) : path_(std::move(path)), impl_(std::make_unique<Impl>()) { impl_->path = path_; }

RunFile::~RunFile() {
  if (!impl_->failed) return;
  // After a failed write, closing would flush metadata that describes data the disk does
  // not hold: the objects are abandoned instead, and the file stays as the last commit
  // left it (a resume clears its open-for-writing flags).
  for (auto& sd : impl_->side) {
    for (auto& d : sd.ds) d.abandon();
    for (Id* d : {&sd.group, &sd.faces_sum, &sd.faces_weight, &sd.faces_max, &sd.faces_count, &sd.faces_upper,
                  &sd.hist_counts, &sd.hist_area, &sd.hist_edges, &sd.verify, &sd.small_faces, &sd.vertices,
                  &sd.percentiles, &sd.digests, &sd.faces_digest})
      d->abandon();
  }
  impl_->state_ds.abandon();
  impl_->report_ds.abandon();
  impl_->report_digest_ds.abandon();
  impl_->file.abandon();
}

namespace {

void create_dataset(hid_t file, const std::string& path, const std::string& name, hid_t type, int cols, hsize_t initial,
                    hsize_t chunk, bool compress, bool extendable) {
  hsize_t c = static_cast<hsize_t>(std::max(cols, 1));
  hsize_t dims[2] = {initial, c};
  hsize_t maxdims[2] = {extendable ? H5S_UNLIMITED : initial, c};
  Id space(H5Screate_simple(cols ? 2 : 1, dims, maxdims));
  Id dcpl(H5Pcreate(H5P_DATASET_CREATE));
  hsize_t ch[2] = {std::max<hsize_t>(1, extendable ? chunk : std::min(chunk, std::max<hsize_t>(initial, 1))), c};
  H5Pset_chunk(dcpl, cols ? 2 : 1, ch);
  if (compress) {
    H5Pset_shuffle(dcpl);
    H5Pset_deflate(dcpl, 1);
  }
  Id lcpl(H5Pcreate(H5P_LINK_CREATE));
  H5Pset_create_intermediate_group(lcpl, 1);
  Id ds(check_id(H5Dcreate2(file, name.c_str(), type, space, lcpl, dcpl, H5P_DEFAULT), path, "create " + name));
}

void create_fixed(hid_t file, const std::string& path, const std::string& name, hid_t type, hsize_t n) {
  hsize_t dims[1] = {n};
  Id space(H5Screate_simple(1, dims, nullptr));
  Id lcpl(H5Pcreate(H5P_LINK_CREATE));
  H5Pset_create_intermediate_group(lcpl, 1);
  Id ds(check_id(H5Dcreate2(file, name.c_str(), type, space, lcpl, H5P_DEFAULT, H5P_DEFAULT), path, "create " + name));
}

}  // namespace

std::unique_ptr<RunFile> RunFile::create(const std::string& path, const RunIdentity& id, const std::string& command_line,
                                         const MeshStats& a, const MeshStats& b, const double h[2], const double step[2],
                                         bool compress) {
  const std::string part = path + ".part";
  remove_tree(part);
  // A creation that fails (a full disk, say) leaves no RUN.h5.part behind.
  struct RemovePart {
    const std::string& p;
    bool keep = false;
    ~RemovePart() {
      if (keep) return;
      try {
        remove_tree(p);
      } catch (...) {
      }
    }
  } guard{part};
  {
    Id fapl = file_access();
    Id file(H5Fcreate(part.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl));
    if (!file.valid()) {
      std::string m = hdf5_message();
      throw IoError(part + ": cannot create the run file" + (m.empty() ? "" : ": " + m));
    }
    Id root(H5Gopen2(file, "/", H5P_DEFAULT));
    write_string_attr(root, "format", "metro-run", part);
    write_num_attr(root, "format_version", std::uint64_t(1), part);
    write_string_attr(root, "metro_version", version(), part);
    write_string_attr(root, "command_line", command_line, part);
    write_identity(root, id, part);
    const MeshStats* stats[2] = {&a, &b};
    for (int m = 0; m < 2; ++m) {
      std::string g = m == 0 ? "/meshes/a" : "/meshes/b";
      Id lcpl(H5Pcreate(H5P_LINK_CREATE));
      H5Pset_create_intermediate_group(lcpl, 1);
      Id grp(check_id(H5Gcreate2(file, g.c_str(), lcpl, H5P_DEFAULT, H5P_DEFAULT), part, "create " + g));
      write_string_attr(grp, "file", stats[m]->file, part);
      write_string_attr(grp, "json", stats[m]->to_json(0), part);
      write_string_attr(grp, "stats", stats[m]->serialize(), part);
    }
    create_fixed(file, part, "/run/state", H5T_STD_I64LE, kStateWords);
    create_dataset(file, part, "/run/report", H5T_STD_U8LE, 0, 0, 4096, false, true);
    create_fixed(file, part, "/run/report_digest", H5T_STD_U64LE, 1);
    {
      Id st(H5Dopen2(file, "/run/state", H5P_DEFAULT));
      std::array<std::int64_t, kStateWords> zero{};
      check(H5Dwrite(st, H5T_NATIVE_INT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, zero.data()), part, "write /run/state");
    }
    for (int s = 0; s < (id.symmetric ? 2 : 1); ++s) {
      std::string base = std::string("/") + side_name(s);
      for (const auto& spec : side_datasets())
        if ((!spec.filtered || id.filtered()) && (!spec.features || id.feature_edges))
          create_dataset(file, part, base + "/" + spec.name, spec.file_type, spec.cols, 0, spec.chunk, spec.compress && compress, true);
      const hsize_t faces = s == 0 ? a.faces : b.faces;
      create_dataset(file, part, base + "/faces/sum", H5T_IEEE_F64LE, 0, faces, kSampleChunk, true, false);
      create_dataset(file, part, base + "/faces/weight", H5T_IEEE_F64LE, 0, faces, kSampleChunk, true, false);
      create_dataset(file, part, base + "/faces/max", H5T_IEEE_F64LE, 0, faces, kSampleChunk, true, false);
      create_dataset(file, part, base + "/faces/count", H5T_STD_U32LE, 0, faces, kSampleChunk, true, false);
      if (id.bounds()) create_dataset(file, part, base + "/faces/upper", H5T_IEEE_F64LE, 0, faces, kSampleChunk, true, false);
      create_fixed(file, part, base + "/histogram/counts", H5T_STD_U64LE, kHistogramBins);
      create_fixed(file, part, base + "/histogram/area", H5T_IEEE_F64LE, kHistogramBins);
      create_fixed(file, part, base + "/histogram/edges", H5T_IEEE_F64LE, kHistogramBins + 1);
      create_fixed(file, part, base + "/verify", H5T_IEEE_F64LE, 2);
      create_fixed(file, part, base + "/small_faces", H5T_IEEE_F64LE, 2);
      create_fixed(file, part, base + "/vertices", H5T_IEEE_F64LE, 4);
      create_fixed(file, part, base + "/percentiles", H5T_IEEE_F64LE, default_percentiles().size());
      create_fixed(file, part, base + "/digests", H5T_STD_U64LE, kFinishDigests);
      if (id.feature_edges) {
        create_fixed(file, part, base + "/feature_edges", H5T_IEEE_F64LE, FeatureStats::kWords);
        create_fixed(file, part, base + "/feature_digest", H5T_STD_U64LE, 2);
        Id fe(H5Dopen2(file, (base + "/feature_edges").c_str(), H5P_DEFAULT));
        std::vector<double> none(FeatureStats::kWords, -1.0);  // not written yet
        check(H5Dwrite(fe, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, none.data()), part, "write feature_edges");
      }
      create_fixed(file, part, base + "/faces/digest", H5T_STD_U64LE,
                   std::max<hsize_t>(1, (faces + kRunRowBlock - 1) / kRunRowBlock));
      {
        Id v(H5Dopen2(file, (base + "/vertices").c_str(), H5P_DEFAULT));
        const double none[4] = {-1, -1, -1, -1};  // not evaluated yet
        check(H5Dwrite(v, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, none), part, "write vertices");
      }
      Id grp(H5Gopen2(file, base.c_str(), H5P_DEFAULT));
      write_num_attr(grp, "lattice_spacing", h[s], part);
      write_num_attr(grp, "step", step[s], part);
      write_string_attr(grp, "pivot", s == 0 ? "a" : "b", part);
    }
    if (file.close() < 0) fail(part, "close");
  }
  // What was written must read back: a full disk can fail HDF5's writes without its close
  // saying so.
  try {
    (void)open_read(part);
  } catch (const ParseError& e) {
    throw IoError(part + ": the new run file does not read back (disk full?): " + e.detail());
  }
  H5garbage_collect();  // (what the reader left on HDF5's free lists)
  rename_file(part, path);
  guard.keep = true;
  return resume(path, id);
}

}  // namespace metro

namespace metro {

namespace {

Id open_file(const std::string& path, unsigned flags) {
  Id fapl = file_access();
  return Id(H5Fopen(path.c_str(), flags, fapl));
}

}  // namespace

std::unique_ptr<RunFile> RunFile::open_read(const std::string& path) {
  if (!file_exists(path)) throw ParseError(path, ParseError::Where::none, 0, "cannot open: No such file or directory");
  if (H5Fis_hdf5(path.c_str()) <= 0) {
    H5Eclear2(H5E_DEFAULT);
    throw ParseError(path, ParseError::Where::none, 0, "not an HDF5 file (not a metro run file)");
  }
  std::unique_ptr<RunFile> r(new RunFile(path));
  // SWMR read: a run being written, or killed, opens too.
  r->impl_->file = open_file(path, H5F_ACC_RDONLY | H5F_ACC_SWMR_READ);
  if (!r->impl_->file.valid()) r->impl_->file = open_file(path, H5F_ACC_RDONLY);
  if (!r->impl_->file.valid()) {
    std::string m = hdf5_message();
    throw ParseError(path, ParseError::Where::none, 0, "cannot open the HDF5 file" + (m.empty() ? "" : ": " + m));
  }
  Id root(H5Gopen2(r->impl_->file, "/", H5P_DEFAULT));
  if (H5Aexists(root, "format") <= 0 || read_string_attr(root, "format", path) != "metro-run")
    throw ParseError(path, ParseError::Where::none, 0, "an HDF5 file, but not a metro run file");
  r->impl_->open_datasets();
  return r;
}

std::unique_ptr<RunFile> RunFile::resume(const std::string& path, const RunIdentity& id) {
  RunIdentity stored;
  bool complete = false;
  try {
    auto reader = open_read(path);
    Id root(H5Gopen2(reader->impl_->file, "/", H5P_DEFAULT));
    stored = read_identity(root, path);
    complete = reader->complete();
    // A run file of metro before 0.3 stored its vertices after the chunks, and no bounds.
    if (!complete && reader->impl_->dataset(0, "chunks/upper") < 0)
      throw MismatchError(path + ": made by a metro before 0.3, which this one cannot continue: start the run again");
    if (!complete && reader->impl_->dataset(0, "chunks/digest") < 0)
      throw MismatchError(path + ": made by a metro before 0.4 (no chunk digests), which this one cannot continue: "
                                 "start the run again");
    // Every committed chunk's data against its digest, before anything is written.
    reader->impl_->verify_all();
  } catch (const ParseError& e) {
    throw MismatchError(path + ": --resume needs a metro run file: " + e.detail());
  }
  H5garbage_collect();  // (the check's buffers, off HDF5's free lists)
  std::string diff = stored.difference(id);
  if (!diff.empty()) throw MismatchError(path + ": the run file was made by another run: " + diff);
  std::unique_ptr<RunFile> r(new RunFile(path));
  if (complete) {
    r = open_read(path);
    return r;
  }
  if (!clear_hdf5_status_flags(path)) throw MismatchError(path + ": not a run file this version of metro can continue");
  r->impl_->file = open_file(path, H5F_ACC_RDWR | H5F_ACC_SWMR_WRITE);
  if (!r->impl_->file.valid()) fail(path, "cannot open the run file for writing");
  r->impl_->writable = true;
  r->impl_->open_datasets();
  for (auto& v : r->impl_->verified) v.assign(v.size(), 1);  // (checked above, by the reader)
  return r;
}

std::vector<ChunkRange> RunFile::plan(Side side, std::vector<ChunkRange> proposed) {
  const int s = static_cast<int>(side);
  Impl& m = *impl_;
  const hid_t ds = m.dataset(s, "chunks/plan");
  const auto planned = static_cast<std::uint64_t>(m.state[st_planned + s]);
  if (planned > 0) {
    std::vector<std::uint64_t> rows(3 * planned);
    m.read_rows(ds, H5T_NATIVE_UINT64, 0, planned, 3, rows.data());
    std::vector<ChunkRange> plan(planned);
    for (std::uint64_t k = 0; k < planned; ++k) plan[k] = {rows[3 * k], rows[3 * k + 1], rows[3 * k + 2]};
    return plan;
  }
  std::vector<std::uint64_t> rows;
  for (const auto& c : proposed) rows.insert(rows.end(), {c.first, c.count, c.max_samples});
  try {
    m.write_rows(ds, H5T_NATIVE_UINT64, 0, proposed.size(), 3, rows.data());
    m.flush();
    m.state[st_planned + s] = static_cast<std::int64_t>(proposed.size());
    m.write_state();
    m.flush();
  } catch (...) {
    m.failed = true;
    throw;
  }
  return proposed;
}

void RunFile::commit(ChunkSamples&& c) {
  Impl& m = *impl_;
  if (m.failed) throw IoError(path_ + ": an earlier write failed");
  struct Guard {
    Impl& m;
    bool ok = false;
    ~Guard() {
      if (!ok) m.failed = true;
    }
  } guard{m};
  const int s = static_cast<int>(c.side);
  if (c.index != committed(side_of(s))) throw InternalError(path_ + ": chunk " + std::to_string(c.index) + " committed out of order");
  const auto n0 = static_cast<std::uint64_t>(m.state[st_samples + s]), n = c.samples.size();
  const auto a0 = static_cast<std::uint64_t>(m.state[st_aggregates + s]), na = c.faces.face.size();
  m.write_rows(m.dataset(s, "samples/position"), H5T_NATIVE_FLOAT, n0, n, 3, c.samples.position.data());
  m.write_rows(m.dataset(s, "samples/distance"), H5T_NATIVE_DOUBLE, n0, n, 0, c.samples.distance.data());
  m.write_rows(m.dataset(s, "samples/face"), H5T_NATIVE_UINT64, n0, n, 0, c.samples.face.data());
  m.write_rows(m.dataset(s, "samples/weight"), H5T_NATIVE_DOUBLE, n0, n, 0, c.samples.weight.data());
  m.write_rows(m.dataset(s, "samples/raster"), H5T_NATIVE_INT32, n0, n, 2, c.samples.raster.data());
  m.write_rows(m.dataset(s, "chunk_faces/face"), H5T_NATIVE_UINT64, a0, na, 0, c.faces.face.data());
  m.write_rows(m.dataset(s, "chunk_faces/sum"), H5T_NATIVE_DOUBLE, a0, na, 0, c.faces.sum.data());
  m.write_rows(m.dataset(s, "chunk_faces/weight"), H5T_NATIVE_DOUBLE, a0, na, 0, c.faces.weight.data());
  m.write_rows(m.dataset(s, "chunk_faces/max"), H5T_NATIVE_DOUBLE, a0, na, 0, c.faces.max.data());
  m.write_rows(m.dataset(s, "chunk_faces/count"), H5T_NATIVE_UINT32, a0, na, 0, c.faces.count.data());
  m.write_rows(m.dataset(s, "chunk_faces/upper"), H5T_NATIVE_DOUBLE, a0, na, 0, c.faces.upper.data());
  const bool filtered = m.dataset(s, "samples/flag") >= 0;
  if (filtered != !c.samples.flag.empty() && n > 0)
    throw InternalError(path_ + ": a chunk's sample flags do not match the run's options");
  if (filtered) m.write_rows(m.dataset(s, "samples/flag"), H5T_NATIVE_UINT8, n0, n, 0, c.samples.flag.data());
  // Its row of the chunk tables, and the digests of its rows (docs/hdf5.md), checked by
  // every later read.
  ChunkRow row{{n0, n}, {a0, na}, {}, c.accumulator.state(), {}};
  const Box3& b = c.bounds;
  const double bounds[6] = {b.empty() ? 0 : b.lo.x, b.empty() ? 0 : b.lo.y, b.empty() ? 0 : b.lo.z,
                            b.empty() ? -1 : b.hi.x, b.empty() ? -1 : b.hi.y, b.empty() ? -1 : b.hi.z};
  std::copy(bounds, bounds + 6, row.bounds);
  c.certified.to_state(row.certified);
  if (filtered) {
    row.apart = c.accumulator.apart().state();
    row.has_apart = true;
    m.write_rows(m.dataset(s, "chunks/apart"), H5T_NATIVE_INT64, c.index, 1, ApartSums::kStateWords, row.apart.data());
  }
  m.write_rows(m.dataset(s, "chunks/samples"), H5T_NATIVE_UINT64, c.index, 1, 2, row.samples);
  m.write_rows(m.dataset(s, "chunks/faces"), H5T_NATIVE_UINT64, c.index, 1, 2, row.faces);
  m.write_rows(m.dataset(s, "chunks/bounds"), H5T_NATIVE_DOUBLE, c.index, 1, 6, row.bounds);
  m.write_rows(m.dataset(s, "chunks/accumulator"), H5T_NATIVE_INT64, c.index, 1, SideAccumulator::kStateWords, row.acc.data());
  m.write_rows(m.dataset(s, "chunks/upper"), H5T_NATIVE_DOUBLE, c.index, 1, BoundStats::kStateWords, row.certified);
  const std::uint64_t digests[2] = {chunk_data_digest(c.index, c.samples, c.faces), row.digest(c.index)};
  m.write_rows(m.dataset(s, "chunks/digest"), H5T_NATIVE_UINT64, c.index, 1, 2, digests);
  // The data first, then the marker that makes it count.
  m.flush();
  m.state[st_committed + s] = static_cast<std::int64_t>(c.index + 1);
  m.state[st_samples + s] = static_cast<std::int64_t>(n0 + n);
  m.state[st_aggregates + s] = static_cast<std::int64_t>(a0 + na);
  m.write_state();
  m.flush();
  m.verified[s].push_back(1);  // (its own rows: nothing to check again in this process)
  m.table[s].push_back(row);
  guard.ok = true;
}

namespace {
#pragma pack(push, 1)
struct FaceAgg {
  std::uint64_t face;
  double sum, weight, max, upper;
  std::uint32_t count;
  bool operator<(const FaceAgg& o) const { return face < o.face; }
};
#pragma pack(pop)
}  // namespace

LabelledPercentiles RunFile::finish_side(Side side, const std::optional<VerifyResult>& verify,
                                         const std::optional<SmallFaces>& small, std::size_t memory,
                                         const std::string& tmp_dir, const Control& ctl) {
  const int s = static_cast<int>(side);
  Impl& m = *impl_;
  struct Guard {
    Impl& m;
    bool ok = false;
    ~Guard() {
      if (!ok) m.failed = true;
    }
  } guard{m};
  const std::size_t block = kRunRowBlock;
  // Per-face aggregates, from chunk order to face order.
  {
    TempDir tmp(tmp_dir, "metro-faces");
    ExternalSorter<FaceAgg> sorter(memory, tmp, "faces");
    const auto total = static_cast<std::uint64_t>(m.state[st_aggregates + s]);
    ctl.begin(std::string(side_name(s)) + ": the faces' table", total + m.side[s].faces, "rows");
    std::vector<std::uint64_t> face(block);
    std::vector<double> sum(block), weight(block), mx(block), upper(block);
    std::vector<std::uint32_t> count(block);
    for (std::uint64_t first = 0; first < total; first += block) {
      const std::size_t n = static_cast<std::size_t>(std::min<std::uint64_t>(block, total - first));
      read_chunk_faces(side, first, n, face, sum, weight, mx, count, upper);
      for (std::size_t i = 0; i < n; ++i) sorter.push({face[i], sum[i], weight[i], mx[i], upper[i], count[i]});
      ctl.update(first + n);
    }
    sorter.finish();
    const std::uint64_t faces = m.side[s].faces;
    FaceAgg next{};
    bool have = sorter.next(next);
    const bool with_upper = m.side[s].faces_upper.valid();
    std::vector<std::uint64_t> digests;
    for (std::uint64_t first = 0; first < faces; first += block) {
      const std::size_t n = static_cast<std::size_t>(std::min<std::uint64_t>(block, faces - first));
      for (std::size_t i = 0; i < n; ++i) {
        if (have && next.face == first + i) {
          sum[i] = next.sum;
          weight[i] = next.weight;
          mx[i] = next.max;
          upper[i] = next.upper;
          count[i] = next.count;
          have = sorter.next(next);
        } else {
          sum[i] = weight[i] = mx[i] = upper[i] = 0;
          count[i] = 0;
        }
      }
      m.write_rows(m.side[s].faces_sum, H5T_NATIVE_DOUBLE, first, n, 0, sum.data());
      m.write_rows(m.side[s].faces_weight, H5T_NATIVE_DOUBLE, first, n, 0, weight.data());
      m.write_rows(m.side[s].faces_max, H5T_NATIVE_DOUBLE, first, n, 0, mx.data());
      m.write_rows(m.side[s].faces_count, H5T_NATIVE_UINT32, first, n, 0, count.data());
      if (with_upper) m.write_rows(m.side[s].faces_upper, H5T_NATIVE_DOUBLE, first, n, 0, upper.data());
      digests.push_back(faces_block_digest(s, first / block, n, sum.data(), weight.data(), mx.data(), count.data(),
                                           with_upper ? upper.data() : nullptr));
      ctl.update(total + first + n);
    }
    ctl.end();
    if (m.side[s].faces_digest.valid())
      m.write_rows(m.side[s].faces_digest, H5T_NATIVE_UINT64, 0, digests.size(), 0, digests.data());
  }
  // The histogram of |e| over [0, max].
  {
    const double top = committed_accumulator(side_of(s)).stats().max;
    std::vector<std::uint64_t> counts(kHistogramBins, 0);
    std::vector<ExactSum> area(kHistogramBins);
    const std::uint64_t total = samples(side_of(s));
    SampleColumns b;
    const HistogramBinning binning(0.0, top, kHistogramBins);
    ctl.begin(std::string(side_name(s)) + ": histogram", total, "samples");
    for (std::uint64_t first = 0; first < total; first += block) {
      const std::size_t n = static_cast<std::size_t>(std::min<std::uint64_t>(block, total - first));
      read_samples(side_of(s), first, n, b, Column::distance | Column::weight | Column::flag);
      const std::size_t kept = keep_included(b, n, 0);  // the samples of the figures
      for (std::size_t i = 0; i < kept; ++i) {
        const std::size_t k = binning.bin(std::fabs(b.distance[i]));
        ++counts[k];
        area[k].add(b.weight[i]);
      }
      ctl.update(first + n);
    }
    ctl.end();
    std::vector<double> a(kHistogramBins), edges(kHistogramBins + 1);
    for (unsigned k = 0; k < kHistogramBins; ++k) a[k] = area[k].value();
    for (unsigned k = 0; k <= kHistogramBins; ++k) edges[k] = binning.edge(k);
    check(H5Dwrite(m.side[s].hist_counts, H5T_NATIVE_UINT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, counts.data()), path_, "histogram");
    check(H5Dwrite(m.side[s].hist_area, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, a.data()), path_, "histogram");
    check(H5Dwrite(m.side[s].hist_edges, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, edges.data()), path_, "histogram");
    m.write_finish_digest(s, fd_histogram, histogram_digest(s, counts, a, edges));
  }
  // The percentiles of |e|.
  const std::vector<PercentileSpec> ps = default_percentiles();
  ctl.begin(std::string(side_name(s)) + ": percentiles", 0, "");
  const std::vector<double> pv = percentiles(side_of(s), ps, memory);
  ctl.end();
  if (m.side[s].percentiles.valid())
    check(H5Dwrite(m.side[s].percentiles, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, pv.data()), path_, "percentiles");
  m.write_finish_digest(s, fd_percentiles, finish_digest(s, fd_percentiles, pv.data(), pv.size() * sizeof(double)));
  const double v[2] = {verify ? static_cast<double>(verify->samples) : -1.0, verify ? verify->max_abs_diff : -1.0};
  check(H5Dwrite(m.side[s].verify, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v), path_, "verify");
  m.write_finish_digest(s, fd_verify, finish_digest(s, fd_verify, v, sizeof v));
  if (m.side[s].small_faces.valid()) {
    const double f[2] = {small ? small->area : -1.0, small ? small->min_area : -1.0};
    check(H5Dwrite(m.side[s].small_faces, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, f), path_, "small_faces");
    m.write_finish_digest(s, fd_small_faces, finish_digest(s, fd_small_faces, f, sizeof f));
  }
  m.flush();
  m.state[st_side_done + s] = 1;
  m.write_state();
  m.flush();
  guard.ok = true;
  return labelled(ps, pv);
}

void RunFile::store_vertices(Side side, const VertexMaxima& v) {
  Impl& m = *impl_;
  const int s = static_cast<int>(side);
  if (!m.side[s].vertices.valid()) return;
  const double f[4] = {static_cast<double>(v.evaluated), v.max[0], v.max[1], v.max[2]};
  try {
    // The digest first: a run killed between the two finds the vertices not stored yet.
    m.write_finish_digest(s, fd_vertices, finish_digest(s, fd_vertices, f, sizeof f));
    m.flush();
    check(H5Dwrite(m.side[s].vertices, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, f), path_, "vertices");
    m.flush();
  } catch (...) {
    m.failed = true;
    throw;
  }
}

void RunFile::write_feature_rows(Side side, std::uint64_t first, const FeatureRows& rows) {
  Impl& m = *impl_;
  const int s = static_cast<int>(side);
  if (!m.side[s].features.valid()) throw InternalError("feature samples in a run file made without --feature-edges");
  try {
    const std::uint64_t n = rows.size();
    m.write_rows(m.dataset(s, "feature_samples/position"), H5T_NATIVE_FLOAT, first, n, 3, rows.position.data());
    m.write_rows(m.dataset(s, "feature_samples/distance"), H5T_NATIVE_DOUBLE, first, n, 0, rows.distance.data());
    m.write_rows(m.dataset(s, "feature_samples/angle"), H5T_NATIVE_DOUBLE, first, n, 0, rows.angle.data());
    m.write_rows(m.dataset(s, "feature_samples/weight"), H5T_NATIVE_DOUBLE, first, n, 0, rows.weight.data());
  } catch (...) {
    m.failed = true;
    throw;
  }
}

void RunFile::store_features(Side side, const FeatureStats& f) {
  Impl& m = *impl_;
  const int s = static_cast<int>(side);
  double w[FeatureStats::kWords];
  f.to_words(w);
  try {
    // The rows first (flushed), then their digest and the figures' (flushed), then the
    // figures: a run killed before them finds the features not written, and a resume
    // writes them all again.
    m.flush();
    const std::uint64_t d[2] = {m.feature_rows_digest(s, f.samples), finish_digest(s, kFinishDigests, w, sizeof w)};
    m.write_rows(m.side[s].feature_digest, H5T_NATIVE_UINT64, 0, 2, 0, d);
    m.flush();
    check(H5Dwrite(m.side[s].features, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, w), path_, "feature_edges");
    m.flush();
  } catch (...) {
    m.failed = true;
    throw;
  }
}

void RunFile::finish(const std::string& report) {
  Impl& m = *impl_;
  try {
    m.write_rows(m.report_ds, H5T_NATIVE_UINT8, 0, report.size(), 0, report.data());
    if (m.report_digest_ds.valid()) {
      const std::uint64_t d = report_digest(report);
      m.write_rows(m.report_digest_ds, H5T_NATIVE_UINT64, 0, 1, 0, &d);
    }
    m.flush();
    m.state[st_complete] = 1;
    m.write_state();
    m.flush();
  } catch (...) {
    m.failed = true;
    throw;
  }
  // A clean close clears the "open for writing" flags.
  for (auto& sd : m.side) {
    sd.ds.clear();
    sd = Impl::SideSets();
  }
  m.state_ds = Id();
  m.report_ds = Id();
  m.report_digest_ds = Id();
  if (m.file.close() < 0) fail(path_, "close");
  m.writable = false;
  // Reopen read-only for what the caller may still ask.
  m.file = open_file(path_, H5F_ACC_RDONLY);
  if (!m.file.valid()) fail(path_, "reopen");
  m.open_datasets();
}

}  // namespace metro
