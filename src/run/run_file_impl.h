#pragma once
// The run file's HDF5 plumbing and its in-memory state (RunFile::Impl), shared by
// run_file.cpp (creating, resuming, committing) and run_file_read.cpp (reading). Private
// to the run stage; only these files include hdf5.h.

#include <hdf5.h>

#include <array>
#include <cmath>
#include <utility>
#include <cstring>
#include <string>
#include <vector>

#include "metro/core/error.h"
#include "metro/run/run_file.h"
#include "metro/sampling/chunk.h"

namespace metro {

// ---------------------------------------------------------------------------------------
// HDF5 plumbing

namespace h5 {

// The deepest message of HDF5's error stack (which names the system error, if any).
inline herr_t walk(unsigned n, const H5E_error2_t* e, void* data) {
  auto* out = static_cast<std::string*>(data);
  if (n == 0 || out->empty()) *out = e->desc ? e->desc : "";
  return 0;
}

// Folded into one line (HDF5's messages hold newlines).
inline std::string hdf5_message() {
  std::string m;
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_UPWARD, walk, &m);
  H5Eclear2(H5E_DEFAULT);
  for (char& c : m)
    if (c == '\n' || c == '\r') c = ' ';
  // A system error's record ("file write failed: time = ..., errno = 27, error message =
  // 'File too large', buf = ...") says what matters in its error message.
  const std::size_t at = m.find("error message = '");
  if (at != std::string::npos) {
    const std::size_t from = at + 17, to = m.find('\'', from);
    const std::size_t cut = m.find(':');
    if (to != std::string::npos) m = (cut < at ? m.substr(0, cut) + ": " : std::string()) + m.substr(from, to - from);
  }
  return m;
}

// HDF5's automatic error printing is per thread (a thread-safe build): off in every
// thread that calls it (the main thread's at start-up, run_file.cpp; the writer's and
// the readers' here, on their first call). Errors are metro's one line.
inline void quiet_thread() {
  thread_local bool quiet = false;
  if (quiet) return;
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  quiet = true;
}

// An hid_t that closes itself.
class Id {
public:
  Id() = default;
  explicit Id(hid_t id) : id_(id) {}
  Id(Id&& o) noexcept : id_(o.id_) { o.id_ = -1; }
  Id& operator=(Id&& o) noexcept {
    std::swap(id_, o.id_);
    return *this;
  }
  ~Id() {
    if (id_ < 0) return;
    switch (H5Iget_type(id_)) {
      case H5I_FILE: H5Fclose(id_); break;
      case H5I_GROUP: H5Gclose(id_); break;
      case H5I_DATASET: H5Dclose(id_); break;
      case H5I_DATASPACE: H5Sclose(id_); break;
      case H5I_DATATYPE: H5Tclose(id_); break;
      case H5I_ATTR: H5Aclose(id_); break;
      case H5I_GENPROP_LST: H5Pclose(id_); break;
      default: break;
    }
  }
  // Closes now, reporting failure (a close flushes).
  herr_t close() {
    herr_t r = 0;
    if (id_ >= 0 && H5Iget_type(id_) == H5I_FILE) r = H5Fclose(id_);
    else if (id_ >= 0) Id(std::exchange(id_, -1));
    id_ = -1;
    return r;
  }
  // Forgets the object without closing it (see RunFile::~RunFile).
  void abandon() { id_ = -1; }
  hid_t get() const { return id_; }
  operator hid_t() const { return id_; }
  bool valid() const { return id_ >= 0; }

private:
  hid_t id_ = -1;
};

[[noreturn]] inline void fail(const std::string& path, const std::string& what) {
  std::string m = hdf5_message();
  throw IoError(path + ": " + what + (m.empty() ? "" : ": " + m));
}

inline hid_t check_id(hid_t id, const std::string& path, const std::string& what) {
  if (id < 0) fail(path, what);
  return id;
}
inline void check(herr_t r, const std::string& path, const char* what) {
  if (r < 0) fail(path, what);
}

constexpr hsize_t kSampleChunk = 16384;
constexpr int kStateWords = 16;
enum State {
  st_complete = 0,
  st_committed = 1,   // + side
  st_samples = 3,     // + side
  st_aggregates = 5,  // + side
  st_planned = 7,     // + side
  st_side_done = 9,   // + side
};

inline const char* side_name(int side) { return metro::side_name(side_of(static_cast<std::size_t>(side))); }

// Datasets of a side, by name under /forward or /backward.
struct DatasetSpec {
  const char* name;
  hid_t file_type;
  int cols;  // 0: rank 1
  hsize_t chunk;
  bool compress;
  bool extendable;
  bool since_0_3 = false;  // absent from older run files
  bool filtered = false;   // only in runs that count samples apart (RunIdentity::filtered, since 0.6.1)
  bool features = false;   // only in runs with --feature-edges (since 0.6.2)
};

// (A function, not a namespace-scope array: H5T_* are calls that open the library, and in
// a static initialiser they could run before H5dont_atexit, run_file.cpp.)
inline const std::vector<DatasetSpec>& side_datasets() {
  static const std::vector<DatasetSpec> specs = {
    {"samples/position", H5T_IEEE_F32LE, 3, kSampleChunk, true, true},
    {"samples/distance", H5T_IEEE_F64LE, 0, kSampleChunk, true, true},
    {"samples/face", H5T_STD_U64LE, 0, kSampleChunk, true, true},
    {"samples/weight", H5T_IEEE_F64LE, 0, kSampleChunk, true, true},
    {"samples/raster", H5T_STD_I32LE, 2, kSampleChunk, true, true},
    {"chunk_faces/face", H5T_STD_U64LE, 0, kSampleChunk, true, true},
    {"chunk_faces/sum", H5T_IEEE_F64LE, 0, kSampleChunk, true, true},
    {"chunk_faces/weight", H5T_IEEE_F64LE, 0, kSampleChunk, true, true},
    {"chunk_faces/max", H5T_IEEE_F64LE, 0, kSampleChunk, true, true},
    {"chunk_faces/count", H5T_STD_U32LE, 0, kSampleChunk, true, true},
    {"chunk_faces/upper", H5T_IEEE_F64LE, 0, kSampleChunk, true, true, true},
    {"chunks/plan", H5T_STD_U64LE, 3, 64, false, true},
    {"chunks/samples", H5T_STD_U64LE, 2, 64, false, true},
    {"chunks/faces", H5T_STD_U64LE, 2, 64, false, true},
    {"chunks/bounds", H5T_IEEE_F64LE, 6, 64, false, true},
    {"chunks/upper", H5T_IEEE_F64LE, BoundStats::kStateWords, 64, false, true, true},
    {"chunks/accumulator", H5T_STD_I64LE, SideAccumulator::kStateWords, 4, false, true},
    // (data digest, row digest) of each chunk, since 0.4 (docs/hdf5.md)
    {"chunks/digest", H5T_STD_U64LE, 2, 64, false, true, true},
    // each sample's SampleFlag bits, and each chunk's ApartSums state
    {"samples/flag", H5T_STD_U8LE, 0, kSampleChunk, true, true, true, true},
    {"chunks/apart", H5T_STD_I64LE, ApartSums::kStateWords, 4, false, true, true, true},
    // the feature-edge samples (--feature-edges), written after the side's chunks
    {"feature_samples/position", H5T_IEEE_F32LE, 3, kSampleChunk, true, true, true, false, true},
    {"feature_samples/distance", H5T_IEEE_F64LE, 0, kSampleChunk, true, true, true, false, true},
    {"feature_samples/angle", H5T_IEEE_F64LE, 0, kSampleChunk, true, true, true, false, true},
    {"feature_samples/weight", H5T_IEEE_F64LE, 0, kSampleChunk, true, true, true, false, true},
  };
  return specs;
}

// The digest of a chunk's rows (docs/hdf5.md): 64 bits over their bytes in memory order,
// eight at a time through a multiply-xorshift mix. It detects damage (a flipped byte, a
// cut, an edited value), not forgery.
inline std::uint64_t digest_mix(std::uint64_t x) {
  x *= 0x9E3779B97F4A7C15ull;
  x ^= x >> 32;
  x *= 0xD6E8FEB86659FD93ull;
  return x ^ (x >> 32);
}
inline std::uint64_t digest_bytes(std::uint64_t h, const void* data, std::size_t n) {
  const unsigned char* p = static_cast<const unsigned char*>(data);
  std::size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    std::uint64_t w;
    std::memcpy(&w, p + i, 8);
    h = digest_mix(h ^ w);
  }
  std::uint64_t t = 0;
  if (i < n) std::memcpy(&t, p + i, n - i);
  return digest_mix(h ^ t ^ (static_cast<std::uint64_t>(n) << 3));
}
template <class T>
inline std::uint64_t digest_of(std::uint64_t h, const std::vector<T>& v) {
  return digest_bytes(h, v.data(), v.size() * sizeof(T));
}
// A chunk's data: its samples' and its faces' rows.
inline std::uint64_t chunk_data_digest(std::uint64_t index, const SampleColumns& c, const FaceColumns& f) {
  std::uint64_t h = digest_mix(index + 1);
  h = digest_of(h, c.position);
  h = digest_of(h, c.distance);
  h = digest_of(h, c.face);
  h = digest_of(h, c.weight);
  h = digest_of(h, c.raster);
  h = digest_of(h, f.face);
  h = digest_of(h, f.sum);
  h = digest_of(h, f.weight);
  h = digest_of(h, f.max);
  h = digest_of(h, f.count);
  h = digest_of(h, f.upper);
  return c.flag.empty() ? h : digest_of(h, c.flag);  // (a filtered run's flags)
}
// What a side's finish writes (and the vertex pass before its chunks), each digested as
// it is written, since 0.5 (docs/hdf5.md): /SIDE/digests holds one digest per entry, and
// /SIDE/faces/digest one per block of kRunRowBlock faces. A seed per side and entry, so
// that no value can be moved to another's place.
enum FinishDigest : int { fd_vertices = 0, fd_histogram, fd_percentiles, fd_verify, fd_small_faces, kFinishDigests };
inline std::uint64_t finish_seed(int side, std::uint64_t what) {
  return digest_mix(0x6d6574726f000000ull ^ (static_cast<std::uint64_t>(side) << 40) ^ what);
}
// Faces [block x kRunRowBlock, + n) of the per-face columns, in face order (upper null
// without bounds).
inline std::uint64_t faces_block_digest(int side, std::uint64_t block, std::size_t n, const double* sum,
                                        const double* weight, const double* max, const std::uint32_t* count,
                                        const double* upper) {
  std::uint64_t h = finish_seed(side, (std::uint64_t(1) << 32) + block);
  h = digest_bytes(h, sum, n * sizeof(double));
  h = digest_bytes(h, weight, n * sizeof(double));
  h = digest_bytes(h, max, n * sizeof(double));
  h = digest_bytes(h, count, n * sizeof(std::uint32_t));
  return digest_bytes(h, upper, upper ? n * sizeof(double) : 0);
}
// Entry `what` of side s's digests: of the n bytes it holds.
inline std::uint64_t finish_digest(int side, int what, const void* data, std::size_t n) {
  return digest_bytes(finish_seed(side, static_cast<std::uint64_t>(what)), data, n);
}
// The histogram's entry: its counts, areas and edges, one after the other.
inline std::uint64_t histogram_digest(int side, const std::vector<std::uint64_t>& counts, const std::vector<double>& area,
                                      const std::vector<double>& edges) {
  std::uint64_t h = finish_seed(side, fd_histogram);
  h = digest_of(h, counts);
  h = digest_of(h, area);
  return digest_of(h, edges);
}
inline std::uint64_t report_digest(const std::string& report) {
  return digest_bytes(finish_seed(2, 0), report.data(), report.size());
}

// A chunk's row of the chunk table: where its rows are, its bounds and accumulators.
struct ChunkRow {
  std::uint64_t samples[2], faces[2];
  double bounds[6];
  std::array<std::int64_t, SideAccumulator::kStateWords> acc;
  double certified[BoundStats::kStateWords];
  std::array<std::int64_t, ApartSums::kStateWords> apart{};
  bool has_apart = false;  // a filtered run's row
  std::uint64_t digest(std::uint64_t index) const {
    std::uint64_t h = digest_mix(~index);
    h = digest_bytes(h, samples, sizeof samples);
    h = digest_bytes(h, faces, sizeof faces);
    h = digest_bytes(h, bounds, sizeof bounds);
    h = digest_bytes(h, acc.data(), sizeof(std::int64_t) * acc.size());
    h = digest_bytes(h, certified, sizeof certified);
    return has_apart ? digest_bytes(h, apart.data(), sizeof(std::int64_t) * apart.size()) : h;
  }
};

inline Id file_access() {
  Id fapl(H5Pcreate(H5P_FILE_ACCESS));
  // SWMR needs the latest file format (superblock v3, extensible-array chunk indices).
  H5Pset_libver_bounds(fapl, H5F_LIBVER_LATEST, H5F_LIBVER_LATEST);
  // A small metadata cache and no sieve buffer beyond 256 KiB: the budget is metro's.
  H5Pset_sieve_buf_size(fapl, std::size_t(256) << 10);
  // One read of each piece of metadata: HDF5 retries a checksum that fails (a SWMR reader
  // racing its writer) up to 100 times with growing sleeps, which on a damaged file is
  // minutes asleep, deaf to signals. metro never reads a file while another process
  // writes it (the writer holds it locked), so a bad checksum is damage, at once.
  H5Pset_metadata_read_attempts(fapl, 1);
  return fapl;
}

inline void write_string_attr(hid_t loc, const char* name, const std::string& v, const std::string& path) {
  Id type(H5Tcopy(H5T_C_S1));
  H5Tset_size(type, std::max<std::size_t>(1, v.size()));
  H5Tset_strpad(type, H5T_STR_NULLPAD);
  Id space(H5Screate(H5S_SCALAR));
  Id a(check_id(H5Acreate2(loc, name, type, space, H5P_DEFAULT, H5P_DEFAULT), path, std::string("attribute ") + name));
  check(H5Awrite(a, type, v.data()), path, name);
}

inline std::string read_string_attr(hid_t loc, const char* name, const std::string& path) {
  if (H5Aexists(loc, name) <= 0) throw ParseError(path, ParseError::Where::none, 0, std::string("not a metro run file (no ") + name + ")");
  Id a(check_id(H5Aopen(loc, name, H5P_DEFAULT), path, name));
  Id type(H5Aget_type(a));
  std::size_t n = H5Tget_size(type);
  std::string v(n, '\0');
  Id mem(H5Tcopy(H5T_C_S1));
  H5Tset_size(mem, n);
  H5Tset_strpad(mem, H5T_STR_NULLPAD);
  check(H5Aread(a, mem, v.data()), path, name);
  while (!v.empty() && v.back() == '\0') v.pop_back();
  return v;
}

template <class T>
inline void write_num_attr(hid_t loc, const char* name, T v, const std::string& path) {
  hid_t t = std::is_same_v<T, double> ? H5T_NATIVE_DOUBLE : (std::is_signed_v<T> ? H5T_NATIVE_INT64 : H5T_NATIVE_UINT64);
  hid_t ft = std::is_same_v<T, double> ? H5T_IEEE_F64LE : (std::is_signed_v<T> ? H5T_STD_I64LE : H5T_STD_U64LE);
  Id space(H5Screate(H5S_SCALAR));
  Id a(check_id(H5Acreate2(loc, name, ft, space, H5P_DEFAULT, H5P_DEFAULT), path, std::string("attribute ") + name));
  using W = std::conditional_t<std::is_same_v<T, double>, double, std::conditional_t<std::is_signed_v<T>, std::int64_t, std::uint64_t>>;
  W w = static_cast<W>(v);
  check(H5Awrite(a, t, &w), path, name);
}

template <class T>
inline T read_num_attr(hid_t loc, const char* name, const std::string& path) {
  if (H5Aexists(loc, name) <= 0) throw ParseError(path, ParseError::Where::none, 0, std::string("not a metro run file (no ") + name + ")");
  Id a(check_id(H5Aopen(loc, name, H5P_DEFAULT), path, name));
  hid_t t = std::is_same_v<T, double> ? H5T_NATIVE_DOUBLE : (std::is_signed_v<T> ? H5T_NATIVE_INT64 : H5T_NATIVE_UINT64);
  using W = std::conditional_t<std::is_same_v<T, double>, double, std::conditional_t<std::is_signed_v<T>, std::int64_t, std::uint64_t>>;
  W w{};
  check(H5Aread(a, t, &w), path, name);
  return static_cast<T>(w);
}

}  // namespace h5


using namespace h5;

// The histogram stored per side.
constexpr unsigned kHistogramBins = 256;

// The identity as attributes of /.

inline void write_identity(hid_t root, const RunIdentity& id, const std::string& path) {
  write_string_attr(root, "mesh_a", id.mesh_a, path);
  write_string_attr(root, "mesh_b", id.mesh_b, path);
  write_num_attr(root, "mesh_a_size", id.size_a, path);
  write_num_attr(root, "mesh_b_size", id.size_b, path);
  write_num_attr(root, "mesh_a_mtime_ns", id.mtime_a, path);
  write_num_attr(root, "mesh_b_mtime_ns", id.mtime_b, path);
  write_num_attr(root, "step", id.step, path);
  write_num_attr(root, "samples", id.samples, path);
  write_num_attr(root, "montecarlo", static_cast<std::uint64_t>(id.montecarlo), path);
  write_num_attr(root, "symmetric", static_cast<std::uint64_t>(id.symmetric), path);
  write_num_attr(root, "seed", id.seed, path);
  write_string_attr(root, "sign_from", id.sign_from, path);
  write_num_attr(root, "crease_angle", id.crease_angle, path);
  write_num_attr(root, "grid_max_edge", id.grid_max_edge, path);
  write_string_attr(root, "transform_a", id.transform_a, path);
  write_string_attr(root, "transform_b", id.transform_b, path);
  write_num_attr(root, "verify", id.verify, path);
  write_num_attr(root, "bound_tolerance", id.bound_tolerance, path);
  if (!id.max_distance.empty()) write_string_attr(root, "max_distance", id.max_distance, path);
  if (id.ignore_boundary) write_num_attr(root, "ignore_boundary", std::uint64_t(1), path);
  if (id.feature_edges) write_num_attr(root, "feature_edges", std::uint64_t(1), path);
}

inline RunIdentity read_identity(hid_t root, const std::string& path) {
  RunIdentity id;
  id.mesh_a = read_string_attr(root, "mesh_a", path);
  id.mesh_b = read_string_attr(root, "mesh_b", path);
  id.size_a = read_num_attr<std::uint64_t>(root, "mesh_a_size", path);
  id.size_b = read_num_attr<std::uint64_t>(root, "mesh_b_size", path);
  id.mtime_a = read_num_attr<std::int64_t>(root, "mesh_a_mtime_ns", path);
  id.mtime_b = read_num_attr<std::int64_t>(root, "mesh_b_mtime_ns", path);
  id.step = read_num_attr<double>(root, "step", path);
  id.samples = read_num_attr<std::uint64_t>(root, "samples", path);
  id.montecarlo = read_num_attr<std::uint64_t>(root, "montecarlo", path) != 0;
  id.symmetric = read_num_attr<std::uint64_t>(root, "symmetric", path) != 0;
  id.seed = read_num_attr<std::uint64_t>(root, "seed", path);
  id.sign_from = read_string_attr(root, "sign_from", path);
  id.crease_angle = read_num_attr<double>(root, "crease_angle", path);
  // (Run files before 0.6 read no range image: the default stands for them.)
  if (H5Aexists(root, "grid_max_edge") > 0) id.grid_max_edge = read_num_attr<double>(root, "grid_max_edge", path);
  if (H5Aexists(root, "transform_a") > 0) id.transform_a = read_string_attr(root, "transform_a", path);
  if (H5Aexists(root, "transform_b") > 0) id.transform_b = read_string_attr(root, "transform_b", path);
  id.verify = read_num_attr<std::uint64_t>(root, "verify", path);
  // Run files of metro before 0.3 have no bounds.
  id.bound_tolerance = H5Aexists(root, "bound_tolerance") > 0 ? read_num_attr<double>(root, "bound_tolerance", path) : -1.0;
  // (Written only when given, since 0.6.1.)
  if (H5Aexists(root, "max_distance") > 0) id.max_distance = read_string_attr(root, "max_distance", path);
  if (H5Aexists(root, "ignore_boundary") > 0)
    id.ignore_boundary = read_num_attr<std::uint64_t>(root, "ignore_boundary", path) != 0;
  if (H5Aexists(root, "feature_edges") > 0)
    id.feature_edges = read_num_attr<std::uint64_t>(root, "feature_edges", path) != 0;
  return id;
}



// ---------------------------------------------------------------------------------------
// The file

struct RunFile::Impl {
  std::string path;
  Id file;
  bool writable = false;
  bool failed = false;  // a write failed: never flush again
  Id state_ds;
  std::array<std::int64_t, kStateWords> state{};
  Id report_ds;
  struct SideSets {
    bool present = false;
    Id group;
    std::vector<Id> ds;  // side_datasets() order
    Id faces_sum, faces_weight, faces_max, faces_count;
    Id faces_upper;  // with bounds
    Id hist_counts, hist_area, hist_edges;
    Id verify;
    Id small_faces, vertices;  // not in run files of metro before 0.2
    Id percentiles;            // nor before 0.3
    Id digests, faces_digest;  // nor before 0.5
    Id features, feature_digest;  // with --feature-edges (since 0.6.2)
    std::uint64_t faces = 0;  // of the pivot
    mutable std::vector<std::uint8_t> faces_verified;  // blocks of faces/* checked
  } side[2];
  Id report_digest_ds;  // not before 0.5

  hid_t dataset(int s, const char* name) const {
    const std::vector<DatasetSpec>& specs = side_datasets();
    for (std::size_t i = 0; i < specs.size(); ++i)
      if (std::strcmp(specs[i].name, name) == 0) return side[s].ds[i];
    return -1;
  }

  void flush() {
    quiet_thread();
    check(H5Fflush(file, H5F_SCOPE_GLOBAL), path, "flush");
  }

  void write_state() {
    quiet_thread();
    check(H5Dwrite(state_ds, H5T_NATIVE_INT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, state.data()), path, "write the commit marker");
  }
  void read_state() {
    if (H5Dread(state_ds, H5T_NATIVE_INT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, state.data()) < 0)
      damaged("cannot read the commit marker");
  }

  static hsize_t rows(hid_t ds) {
    Id space(H5Dget_space(ds));
    hsize_t dims[2] = {0, 0};
    H5Sget_simple_extent_dims(space, dims, nullptr);
    return dims[0];
  }

  // Writes n rows at `first` (extending the dataset if needed, never shrinking it).
  void write_rows(hid_t ds, hid_t mem_type, std::uint64_t first, std::uint64_t n, int cols, const void* data) {
    quiet_thread();
    if (n == 0) return;
    hsize_t have = rows(ds);
    hsize_t need = first + n;
    hsize_t c = static_cast<hsize_t>(std::max(cols, 1));
    if (need > have) {
      hsize_t dims[2] = {need, c};
      check(H5Dset_extent(ds, dims), path, "extend a dataset");
    }
    Id space(H5Dget_space(ds));
    hsize_t start[2] = {first, 0}, count[2] = {n, c};
    H5Sselect_hyperslab(space, H5S_SELECT_SET, start, nullptr, count, nullptr);
    Id mem(H5Screate_simple(cols ? 2 : 1, count, nullptr));
    check(H5Dwrite(ds, mem_type, mem, space, H5P_DEFAULT, data), path, "write");
  }
  // A read that fails is damage to the file (exit 2), whatever HDF5 says (a bad
  // checksum, "inflate() failed", a row past the end).
  [[noreturn]] void damaged(const std::string& what) const {
    std::string m = hdf5_message();
    throw ParseError(path, ParseError::Where::none, 0, "damaged run file: " + what + (m.empty() ? "" : ": " + m));
  }
  void read_ok(herr_t r, const char* what) const {
    if (r < 0) damaged(std::string("cannot read ") + what);
  }
  // A count stored as a double: a whole number in [0, 2^63), else damage.
  std::uint64_t count_of(double v, const char* what) const {
    if (!(v >= 0 && v < 9.2e18) || v != std::floor(v)) damaged(std::string(what) + " holds an impossible count");
    return static_cast<std::uint64_t>(v);
  }
  void read_rows(hid_t ds, hid_t mem_type, std::uint64_t first, std::uint64_t n, int cols, void* data) const {
    quiet_thread();
    if (n == 0) return;
    if (ds < 0) damaged("a dataset is missing");
    hsize_t c = static_cast<hsize_t>(std::max(cols, 1));
    Id space(H5Dget_space(ds));
    hsize_t have[2] = {0, 0};
    H5Sget_simple_extent_dims(space, have, nullptr);
    if (first + n > have[0] || first + n < first) damaged("rows past a dataset's end");
    hsize_t start[2] = {first, 0}, count[2] = {n, c};
    if (H5Sselect_hyperslab(space, H5S_SELECT_SET, start, nullptr, count, nullptr) < 0) damaged("rows past a dataset's end");
    Id mem(H5Screate_simple(cols ? 2 : 1, count, nullptr));
    if (H5Dread(ds, mem_type, mem, space, H5P_DEFAULT, data) < 0) damaged("cannot read a dataset");
  }

  // ---- digests (docs/hdf5.md) ----
  mutable std::vector<std::uint8_t> verified[2];  // chunks whose data digest was checked
  std::vector<ChunkRow> table[2];                  // the committed chunks' rows, read at open
  std::vector<ChunkRow> chunk_rows(int s, std::uint64_t n) const;
  // Committed chunk k of side s's row (damage if there is no such chunk).
  const ChunkRow& table_row(int s, std::uint64_t k) const {
    if (k >= table[s].size()) damaged(std::string(side_name(s)) + ": chunk " + std::to_string(k) + " is not committed");
    return table[s][k];
  }
  // Rows [first, first + n) of the samples' columns `what`, and of every chunk_faces
  // column, as they are in the file (no digest checked).
  void read_sample_columns(int s, std::uint64_t first, std::size_t n, SampleColumns& out, ColumnSet what) const;
  void read_face_columns(int s, std::uint64_t first, std::size_t n, std::vector<std::uint64_t>& face, std::vector<double>& sum,
                         std::vector<double>& weight, std::vector<double>& max, std::vector<std::uint32_t>& count,
                         std::vector<double>& upper) const;
  // The state against the chunk table: every committed chunk's row digest, their rows
  // contiguous and adding up to the state's counts, "complete" only with every side done.
  // ParseError (exit 2) naming what disagrees.
  void verify_structure();
  // A complete run's /run/report against its digest.
  void verify_report() const;
  // The data digest of chunk k of side s (once per open file). `keep`: the chunk's sample
  // columns, read for the check, kept for the reads that follow it (read_samples).
  void verify_chunk(int s, std::uint64_t k, bool keep = false) const;
  // The sample columns of the chunk last checked for a reader (side -1: none), from row
  // `first`: a reader's blocks of that chunk are copied from them, not inflated again.
  mutable int kept_side = -1;
  mutable std::uint64_t kept_first = 0;
  mutable SampleColumns kept;
  void drop_kept() const {
    kept = SampleColumns();
    kept_side = -1;
  }
  // Rows [first, first + n) of side s from `kept` into `out`, if it holds them all.
  bool read_kept(int s, std::uint64_t first, std::size_t n, SampleColumns& out, ColumnSet what) const;
  // Every committed chunk's (a resume's check before it writes anything).
  void verify_all() const {
    for (int s = 0; s < 2; ++s)
      for (std::uint64_t k = 0; k < verified[s].size(); ++k) verify_chunk(s, k);
  }
  // Every chunk holding sample rows [first, first + n) (or face rows, !samples).
  void verify_rows(int s, bool samples, std::uint64_t first, std::uint64_t n, bool keep = false) const;

  // An object the run file must hold: its absence is damage.
  hid_t need(hid_t id, const std::string& what) const {
    if (id < 0) damaged("cannot " + what);
    return id;
  }

  void open_side_datasets(int s) {
    SideSets& sd = side[s];
    std::string base = std::string("/") + side_name(s);
    sd.present = H5Lexists(file, base.c_str(), H5P_DEFAULT) > 0;
    if (!sd.present) return;
    sd.group = Id(need(H5Gopen2(file, base.c_str(), H5P_DEFAULT), "open " + base));
    Id dapl(H5Pcreate(H5P_DATASET_ACCESS));
    // Room in the chunk cache for the partly filled last chunk of each dataset.
    H5Pset_chunk_cache(dapl, 101, std::size_t(256) << 10, 1.0);
    sd.ds.clear();
    for (const auto& spec : side_datasets()) {
      std::string n = base + "/" + spec.name;
      // (Run files of metro before 0.3 have no bounds' datasets.)
      if ((spec.since_0_3 || spec.filtered || spec.features) && H5Lexists(file, n.c_str(), H5P_DEFAULT) <= 0) sd.ds.emplace_back();
      else sd.ds.emplace_back(need(H5Dopen2(file, n.c_str(), dapl), "open " + n));
    }
    auto open = [&](const std::string& n) { return Id(need(H5Dopen2(file, (base + "/" + n).c_str(), dapl), "open " + base + "/" + n)); };
    sd.faces_sum = open("faces/sum");
    sd.faces_weight = open("faces/weight");
    sd.faces_max = open("faces/max");
    sd.faces_count = open("faces/count");
    if (H5Lexists(file, (base + "/faces/upper").c_str(), H5P_DEFAULT) > 0) sd.faces_upper = open("faces/upper");
    sd.hist_counts = open("histogram/counts");
    sd.hist_area = open("histogram/area");
    sd.hist_edges = open("histogram/edges");
    sd.verify = open("verify");
    if (H5Lexists(file, (base + "/small_faces").c_str(), H5P_DEFAULT) > 0) sd.small_faces = open("small_faces");
    if (H5Lexists(file, (base + "/vertices").c_str(), H5P_DEFAULT) > 0) sd.vertices = open("vertices");
    if (H5Lexists(file, (base + "/percentiles").c_str(), H5P_DEFAULT) > 0) sd.percentiles = open("percentiles");
    if (H5Lexists(file, (base + "/digests").c_str(), H5P_DEFAULT) > 0) {
      sd.digests = open("digests");
      sd.faces_digest = open("faces/digest");
    }
    if (H5Lexists(file, (base + "/feature_edges").c_str(), H5P_DEFAULT) > 0) {
      sd.features = open("feature_edges");
      sd.feature_digest = open("feature_digest");
    }
    sd.faces = rows(sd.faces_sum);
    sd.faces_verified.assign(sd.faces_digest.valid() ? (sd.faces + kRunRowBlock - 1) / kRunRowBlock : 0, 0);
  }

  // ---- the finish's digests (since 0.5) ----
  // Writes entry `what` of side s's digests.
  void write_finish_digest(int s, int what, std::uint64_t d) {
    if (side[s].digests.valid())
      write_rows(side[s].digests, H5T_NATIVE_UINT64, static_cast<std::uint64_t>(what), 1, 0, &d);
  }
  // Entry `what` against `d`, the digest of what was just read: damage if they differ.
  void check_finish_digest(int s, int what, std::uint64_t d, const char* name) const {
    if (!side[s].digests.valid()) return;  // (run files before 0.5)
    std::uint64_t stored = 0;
    read_rows(side[s].digests, H5T_NATIVE_UINT64, static_cast<std::uint64_t>(what), 1, 0, &stored);
    if (stored != d) damaged(std::string(side_name(s)) + ": " + name + " does not match its digest");
  }
  // The digest of side s's feature samples [0, n), read back block by block.
  std::uint64_t feature_rows_digest(int s, std::uint64_t n) const {
    std::uint64_t h = finish_seed(s, kFinishDigests + 1);
    std::vector<float> position;
    std::vector<double> distance, angle, weight;
    for_each_row_block(n, [&](std::uint64_t first, std::size_t k) {
      position.resize(3 * k);
      distance.resize(k);
      angle.resize(k);
      weight.resize(k);
      read_rows(dataset(s, "feature_samples/position"), H5T_NATIVE_FLOAT, first, k, 3, position.data());
      read_rows(dataset(s, "feature_samples/distance"), H5T_NATIVE_DOUBLE, first, k, 0, distance.data());
      read_rows(dataset(s, "feature_samples/angle"), H5T_NATIVE_DOUBLE, first, k, 0, angle.data());
      read_rows(dataset(s, "feature_samples/weight"), H5T_NATIVE_DOUBLE, first, k, 0, weight.data());
      h = digest_of(digest_of(digest_of(digest_of(h, position), distance), angle), weight);
    });
    return h;
  }
  // Every block of faces/* holding rows [first, first + n) against its digest (once per
  // open file), when the side is done.
  void verify_face_blocks(int s, std::uint64_t first, std::uint64_t n) const;

  void open_datasets() {
    state_ds = Id(need(H5Dopen2(file, "/run/state", H5P_DEFAULT), "open /run/state"));
    report_ds = Id(need(H5Dopen2(file, "/run/report", H5P_DEFAULT), "open /run/report"));
    if (H5Lexists(file, "/run/report_digest", H5P_DEFAULT) > 0)
      report_digest_ds = Id(need(H5Dopen2(file, "/run/report_digest", H5P_DEFAULT), "open /run/report_digest"));
    read_state();
    for (int s = 0; s < 2; ++s) open_side_datasets(s);
    verify_structure();
    verify_report();
  }
};

}  // namespace metro
