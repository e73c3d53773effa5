// The HDF5 run file. The only translation unit that uses HDF5's API (docs/hdf5.md).

#include "metro/run/run_file.h"

#include "metro/accumulate/histogram.h"

#include <hdf5.h>
#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <utility>
#include <fcntl.h>
#include <unistd.h>

#include "metro/core/error.h"
#include "metro/accumulate/exact_sum.h"
#include "metro/ingest/external_sort.h"
#include "metro/core/temp_dir.h"
#include "metro/core/version.h"

namespace metro {

// ---------------------------------------------------------------------------------------
// lookup3 and the superblock

std::uint32_t jenkins_lookup3(const void* data, std::size_t length, std::uint32_t initval) {
  auto rot = [](std::uint32_t x, int k) { return (x << k) | (x >> (32 - k)); };
  const auto* k = static_cast<const std::uint8_t*>(data);
  std::uint32_t a, b, c;
  a = b = c = 0xdeadbeefu + static_cast<std::uint32_t>(length) + initval;
  while (length > 12) {
    a += k[0] + (std::uint32_t(k[1]) << 8) + (std::uint32_t(k[2]) << 16) + (std::uint32_t(k[3]) << 24);
    b += k[4] + (std::uint32_t(k[5]) << 8) + (std::uint32_t(k[6]) << 16) + (std::uint32_t(k[7]) << 24);
    c += k[8] + (std::uint32_t(k[9]) << 8) + (std::uint32_t(k[10]) << 16) + (std::uint32_t(k[11]) << 24);
    a -= c; a ^= rot(c, 4);  c += b;
    b -= a; b ^= rot(a, 6);  a += c;
    c -= b; c ^= rot(b, 8);  b += a;
    a -= c; a ^= rot(c, 16); c += b;
    b -= a; b ^= rot(a, 19); a += c;
    c -= b; c ^= rot(b, 4);  b += a;
    length -= 12;
    k += 12;
  }
  switch (length) {
    case 12: c += std::uint32_t(k[11]) << 24; [[fallthrough]];
    case 11: c += std::uint32_t(k[10]) << 16; [[fallthrough]];
    case 10: c += std::uint32_t(k[9]) << 8; [[fallthrough]];
    case 9: c += k[8]; [[fallthrough]];
    case 8: b += std::uint32_t(k[7]) << 24; [[fallthrough]];
    case 7: b += std::uint32_t(k[6]) << 16; [[fallthrough]];
    case 6: b += std::uint32_t(k[5]) << 8; [[fallthrough]];
    case 5: b += k[4]; [[fallthrough]];
    case 4: a += std::uint32_t(k[3]) << 24; [[fallthrough]];
    case 3: a += std::uint32_t(k[2]) << 16; [[fallthrough]];
    case 2: a += std::uint32_t(k[1]) << 8; [[fallthrough]];
    case 1: a += k[0]; break;
    case 0: return c;
  }
  c ^= b; c -= rot(b, 14);
  a ^= c; a -= rot(c, 11);
  b ^= a; b -= rot(a, 25);
  c ^= b; c -= rot(b, 16);
  a ^= c; a -= rot(c, 4);
  b ^= a; b -= rot(a, 14);
  c ^= b; c -= rot(b, 24);
  return c;
}

bool clear_hdf5_status_flags(const std::string& path) {
  // Superblock version 2/3 with 8-byte offsets and lengths: signature (8), version,
  // offset size, length size, consistency flags, base address, extension address,
  // end-of-file address, root object header address, checksum: 48 bytes at offset 0.
  static const unsigned char signature[8] = {0x89, 'H', 'D', 'F', '\r', '\n', 0x1a, '\n'};
  int fd = ::open(path.c_str(), O_RDWR | O_CLOEXEC);
  if (fd < 0) throw IoError(errno_message(path, errno));
  unsigned char sb[48];
  bool ok = ::pread(fd, sb, sizeof sb, 0) == static_cast<ssize_t>(sizeof sb) && std::memcmp(sb, signature, 8) == 0 &&
            (sb[8] == 2 || sb[8] == 3) && sb[9] == 8 && sb[10] == 8;
  std::uint32_t stored = 0;
  if (ok) {
    std::memcpy(&stored, sb + 44, 4);
    ok = stored == jenkins_lookup3(sb, 44);
  }
  if (!ok) {
    ::close(fd);
    return false;
  }
  struct stat st {};
  ::fstat(fd, &st);
  std::uint64_t eoa;
  std::memcpy(&eoa, sb + 28, 8);
  const auto size = static_cast<std::uint64_t>(st.st_size);
  if (sb[11] == 0 && eoa >= size) {
    ::close(fd);
    return true;
  }
  sb[11] = 0;
  eoa = std::max(eoa, size);
  std::memcpy(sb + 28, &eoa, 8);
  const std::uint32_t sum = jenkins_lookup3(sb, 44);
  std::memcpy(sb + 44, &sum, 4);
  try {
    pwrite_all(fd, sb, sizeof sb, 0, path);
  } catch (...) {
    ::close(fd);
    throw;
  }
  close_fd(fd, path);
  return true;
}

// ---------------------------------------------------------------------------------------
// HDF5 plumbing

namespace {

// The deepest message of HDF5's error stack (which names the system error, if any).
herr_t walk(unsigned n, const H5E_error2_t* e, void* data) {
  auto* out = static_cast<std::string*>(data);
  if (n == 0 || out->empty()) *out = e->desc ? e->desc : "";
  return 0;
}

std::string hdf5_message() {
  std::string m;
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_UPWARD, walk, &m);
  H5Eclear2(H5E_DEFAULT);
  return m;
}

// Before any other call: no error stack printed, and nothing flushed by an atexit
// handler — a run file whose writes failed must stay as its last commit left it.
struct Quiet {
  Quiet() {
    H5dont_atexit();
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  }
};
const Quiet quiet_hdf5;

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

[[noreturn]] void fail(const std::string& path, const std::string& what) {
  std::string m = hdf5_message();
  throw IoError(path + ": " + what + (m.empty() ? "" : ": " + m));
}

hid_t check_id(hid_t id, const std::string& path, const std::string& what) {
  if (id < 0) fail(path, what);
  return id;
}
void check(herr_t r, const std::string& path, const char* what) {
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

const char* side_name(int side) { return metro::side_name(side_of(static_cast<std::size_t>(side))); }

// Datasets of a side, by name under /forward or /backward.
struct DatasetSpec {
  const char* name;
  hid_t file_type;
  int cols;  // 0: rank 1
  hsize_t chunk;
  bool compress;
  bool extendable;
};

const DatasetSpec kSideDatasets[] = {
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
    {"chunks/plan", H5T_STD_U64LE, 3, 64, false, true},
    {"chunks/samples", H5T_STD_U64LE, 2, 64, false, true},
    {"chunks/faces", H5T_STD_U64LE, 2, 64, false, true},
    {"chunks/bounds", H5T_IEEE_F64LE, 6, 64, false, true},
    {"chunks/accumulator", H5T_STD_I64LE, SideAccumulator::kStateWords, 4, false, true},
};

Id file_access() {
  Id fapl(H5Pcreate(H5P_FILE_ACCESS));
  // SWMR needs the latest file format (superblock v3, extensible-array chunk indices).
  H5Pset_libver_bounds(fapl, H5F_LIBVER_LATEST, H5F_LIBVER_LATEST);
  // A small metadata cache and no sieve buffer beyond 256 KiB: the budget is metro's.
  H5Pset_sieve_buf_size(fapl, std::size_t(256) << 10);
  return fapl;
}

void write_string_attr(hid_t loc, const char* name, const std::string& v, const std::string& path) {
  Id type(H5Tcopy(H5T_C_S1));
  H5Tset_size(type, std::max<std::size_t>(1, v.size()));
  H5Tset_strpad(type, H5T_STR_NULLPAD);
  Id space(H5Screate(H5S_SCALAR));
  Id a(check_id(H5Acreate2(loc, name, type, space, H5P_DEFAULT, H5P_DEFAULT), path, std::string("attribute ") + name));
  check(H5Awrite(a, type, v.data()), path, name);
}

std::string read_string_attr(hid_t loc, const char* name, const std::string& path) {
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
void write_num_attr(hid_t loc, const char* name, T v, const std::string& path) {
  hid_t t = std::is_same_v<T, double> ? H5T_NATIVE_DOUBLE : (std::is_signed_v<T> ? H5T_NATIVE_INT64 : H5T_NATIVE_UINT64);
  hid_t ft = std::is_same_v<T, double> ? H5T_IEEE_F64LE : (std::is_signed_v<T> ? H5T_STD_I64LE : H5T_STD_U64LE);
  Id space(H5Screate(H5S_SCALAR));
  Id a(check_id(H5Acreate2(loc, name, ft, space, H5P_DEFAULT, H5P_DEFAULT), path, std::string("attribute ") + name));
  using W = std::conditional_t<std::is_same_v<T, double>, double, std::conditional_t<std::is_signed_v<T>, std::int64_t, std::uint64_t>>;
  W w = static_cast<W>(v);
  check(H5Awrite(a, t, &w), path, name);
}

template <class T>
T read_num_attr(hid_t loc, const char* name, const std::string& path) {
  if (H5Aexists(loc, name) <= 0) throw ParseError(path, ParseError::Where::none, 0, std::string("not a metro run file (no ") + name + ")");
  Id a(check_id(H5Aopen(loc, name, H5P_DEFAULT), path, name));
  hid_t t = std::is_same_v<T, double> ? H5T_NATIVE_DOUBLE : (std::is_signed_v<T> ? H5T_NATIVE_INT64 : H5T_NATIVE_UINT64);
  using W = std::conditional_t<std::is_same_v<T, double>, double, std::conditional_t<std::is_signed_v<T>, std::int64_t, std::uint64_t>>;
  W w{};
  check(H5Aread(a, t, &w), path, name);
  return static_cast<T>(w);
}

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
  for (const std::string& s :
       {d("the first mesh", mesh_a, o.mesh_a), d("the second mesh", mesh_b, o.mesh_b),
        d("the first mesh's size", std::to_string(size_a), std::to_string(o.size_a)),
        d("the second mesh's size", std::to_string(size_b), std::to_string(o.size_b)),
        d("the first mesh's modification time", std::to_string(mtime_a), std::to_string(o.mtime_a)),
        d("the second mesh's modification time", std::to_string(mtime_b), std::to_string(o.mtime_b)),
        d("the step", num(step), num(o.step)), d("the sample count", std::to_string(samples), std::to_string(o.samples)),
        d("the sampling", montecarlo ? "montecarlo" : "scan conversion", o.montecarlo ? "montecarlo" : "scan conversion"),
        d("-s", symmetric ? "on" : "off", o.symmetric ? "on" : "off"), d("the seed", std::to_string(seed), std::to_string(o.seed)),
        d("--sign-from", sign_from, o.sign_from), d("the crease angle", num(crease_angle), num(o.crease_angle)),
        d("--verify", std::to_string(verify), std::to_string(o.verify))}) {
    if (!s.empty()) return s;
  }
  return "";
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
    std::vector<Id> ds;  // kSideDatasets order
    Id faces_sum, faces_weight, faces_max, faces_count;
    Id hist_counts, hist_area, hist_edges;
    Id verify;
    std::uint64_t faces = 0;  // of the pivot
  } side[2];

  hid_t dataset(int s, const char* name) const {
    for (std::size_t i = 0; i < std::size(kSideDatasets); ++i)
      if (std::strcmp(kSideDatasets[i].name, name) == 0) return side[s].ds[i];
    return -1;
  }

  void flush() { check(H5Fflush(file, H5F_SCOPE_GLOBAL), path, "flush"); }

  void write_state() {
    check(H5Dwrite(state_ds, H5T_NATIVE_INT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, state.data()), path, "write the commit marker");
  }
  void read_state() {
    check(H5Dread(state_ds, H5T_NATIVE_INT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, state.data()), path, "read the commit marker");
  }

  static hsize_t rows(hid_t ds) {
    Id space(H5Dget_space(ds));
    hsize_t dims[2] = {0, 0};
    H5Sget_simple_extent_dims(space, dims, nullptr);
    return dims[0];
  }

  // Writes n rows at `first` (extending the dataset if needed, never shrinking it).
  void write_rows(hid_t ds, hid_t mem_type, std::uint64_t first, std::uint64_t n, int cols, const void* data) {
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
  void read_rows(hid_t ds, hid_t mem_type, std::uint64_t first, std::uint64_t n, int cols, void* data) const {
    if (n == 0) return;
    hsize_t c = static_cast<hsize_t>(std::max(cols, 1));
    Id space(H5Dget_space(ds));
    hsize_t start[2] = {first, 0}, count[2] = {n, c};
    if (H5Sselect_hyperslab(space, H5S_SELECT_SET, start, nullptr, count, nullptr) < 0) fail(path, "read past a dataset's end");
    Id mem(H5Screate_simple(cols ? 2 : 1, count, nullptr));
    check(H5Dread(ds, mem_type, mem, space, H5P_DEFAULT, data), path, "read");
  }

  void open_side_datasets(int s) {
    SideSets& sd = side[s];
    std::string base = std::string("/") + side_name(s);
    sd.present = H5Lexists(file, base.c_str(), H5P_DEFAULT) > 0;
    if (!sd.present) return;
    sd.group = Id(check_id(H5Gopen2(file, base.c_str(), H5P_DEFAULT), path, base));
    Id dapl(H5Pcreate(H5P_DATASET_ACCESS));
    // Room in the chunk cache for the partly filled last chunk of each dataset.
    H5Pset_chunk_cache(dapl, 101, std::size_t(256) << 10, 1.0);
    sd.ds.clear();
    for (const auto& spec : kSideDatasets) {
      std::string n = base + "/" + spec.name;
      sd.ds.emplace_back(check_id(H5Dopen2(file, n.c_str(), dapl), path, "open " + n));
    }
    auto open = [&](const std::string& n) { return Id(check_id(H5Dopen2(file, (base + "/" + n).c_str(), dapl), path, "open " + base + "/" + n)); };
    sd.faces_sum = open("faces/sum");
    sd.faces_weight = open("faces/weight");
    sd.faces_max = open("faces/max");
    sd.faces_count = open("faces/count");
    sd.hist_counts = open("histogram/counts");
    sd.hist_area = open("histogram/area");
    sd.hist_edges = open("histogram/edges");
    sd.verify = open("verify");
    sd.faces = rows(sd.faces_sum);
  }

  void open_datasets() {
    state_ds = Id(check_id(H5Dopen2(file, "/run/state", H5P_DEFAULT), path, "open /run/state"));
    report_ds = Id(check_id(H5Dopen2(file, "/run/report", H5P_DEFAULT), path, "open /run/report"));
    read_state();
    for (int s = 0; s < 2; ++s) open_side_datasets(s);
  }
};

RunFile::RunFile(std::string path) : path_(std::move(path)), impl_(std::make_unique<Impl>()) { impl_->path = path_; }

RunFile::~RunFile() {
  if (!impl_->failed) return;
  // After a failed write, closing would flush metadata that describes data the disk does
  // not hold: the objects are abandoned instead, and the file stays as the last commit
  // left it (a resume clears its open-for-writing flags).
  for (auto& sd : impl_->side) {
    for (auto& d : sd.ds) d.abandon();
    for (Id* d : {&sd.group, &sd.faces_sum, &sd.faces_weight, &sd.faces_max, &sd.faces_count, &sd.hist_counts,
                  &sd.hist_area, &sd.hist_edges, &sd.verify})
      d->abandon();
  }
  impl_->state_ds.abandon();
  impl_->report_ds.abandon();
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

constexpr unsigned kHistogramBins = 256;

void write_identity(hid_t root, const RunIdentity& id, const std::string& path) {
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
  write_num_attr(root, "verify", id.verify, path);
}

RunIdentity read_identity(hid_t root, const std::string& path) {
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
  id.verify = read_num_attr<std::uint64_t>(root, "verify", path);
  return id;
}

}  // namespace

std::unique_ptr<RunFile> RunFile::create(const std::string& path, const RunIdentity& id, const std::string& command_line,
                                         const MeshStats& a, const MeshStats& b, const double h[2], const double step[2]) {
  const std::string part = path + ".part";
  remove_tree(part);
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
    {
      Id st(H5Dopen2(file, "/run/state", H5P_DEFAULT));
      std::array<std::int64_t, kStateWords> zero{};
      check(H5Dwrite(st, H5T_NATIVE_INT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, zero.data()), part, "write /run/state");
    }
    for (int s = 0; s < (id.symmetric ? 2 : 1); ++s) {
      std::string base = std::string("/") + side_name(s);
      for (const auto& spec : kSideDatasets)
        create_dataset(file, part, base + "/" + spec.name, spec.file_type, spec.cols, 0, spec.chunk, spec.compress, true);
      const hsize_t faces = s == 0 ? a.faces : b.faces;
      create_dataset(file, part, base + "/faces/sum", H5T_IEEE_F64LE, 0, faces, kSampleChunk, true, false);
      create_dataset(file, part, base + "/faces/weight", H5T_IEEE_F64LE, 0, faces, kSampleChunk, true, false);
      create_dataset(file, part, base + "/faces/max", H5T_IEEE_F64LE, 0, faces, kSampleChunk, true, false);
      create_dataset(file, part, base + "/faces/count", H5T_STD_U32LE, 0, faces, kSampleChunk, true, false);
      create_fixed(file, part, base + "/histogram/counts", H5T_STD_U64LE, kHistogramBins);
      create_fixed(file, part, base + "/histogram/area", H5T_IEEE_F64LE, kHistogramBins);
      create_fixed(file, part, base + "/histogram/edges", H5T_IEEE_F64LE, kHistogramBins + 1);
      create_fixed(file, part, base + "/verify", H5T_IEEE_F64LE, 2);
      Id grp(H5Gopen2(file, base.c_str(), H5P_DEFAULT));
      write_num_attr(grp, "lattice_spacing", h[s], part);
      write_num_attr(grp, "step", step[s], part);
      write_string_attr(grp, "pivot", s == 0 ? "a" : "b", part);
    }
    if (file.close() < 0) fail(part, "close");
  }
  rename_file(part, path);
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
  } catch (const ParseError& e) {
    throw MismatchError(path + ": --resume needs a metro run file: " + e.detail());
  }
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
  return r;
}

bool RunFile::complete() const { return impl_->state[st_complete] != 0; }
bool RunFile::side_done(Side side) const { return impl_->state[st_side_done + static_cast<int>(side)] != 0; }
std::uint64_t RunFile::committed(Side side) const {
  return static_cast<std::uint64_t>(impl_->state[st_committed + static_cast<int>(side)]);
}
std::uint64_t RunFile::samples(Side side) const {
  return static_cast<std::uint64_t>(impl_->state[st_samples + static_cast<int>(side)]);
}

SideAccumulator RunFile::chunk_accumulator(Side which_side, std::uint64_t chunk) const {
  const int side = static_cast<int>(which_side);
  std::array<std::int64_t, SideAccumulator::kStateWords> st;
  impl_->read_rows(impl_->dataset(side, "chunks/accumulator"), H5T_NATIVE_INT64, chunk, 1, SideAccumulator::kStateWords, st.data());
  return SideAccumulator::from_state(st);
}

SideAccumulator RunFile::committed_accumulator(Side which_side) const {
  SideAccumulator a;
  for (std::uint64_t k = 0; k < committed(which_side); ++k) a.merge(chunk_accumulator(which_side, k));
  return a;
}

std::vector<ChunkRange> RunFile::plan(Side which_side, std::vector<ChunkRange> proposed) {
  const int side = static_cast<int>(which_side);
  Impl& m = *impl_;
  const hid_t ds = m.dataset(side, "chunks/plan");
  const auto planned = static_cast<std::uint64_t>(m.state[st_planned + side]);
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
    m.state[st_planned + side] = static_cast<std::int64_t>(proposed.size());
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
  const std::uint64_t samples_row[2] = {n0, n}, faces_row[2] = {a0, na};
  m.write_rows(m.dataset(s, "chunks/samples"), H5T_NATIVE_UINT64, c.index, 1, 2, samples_row);
  m.write_rows(m.dataset(s, "chunks/faces"), H5T_NATIVE_UINT64, c.index, 1, 2, faces_row);
  const Box3& b = c.bounds;
  const double bounds[6] = {b.empty() ? 0 : b.lo.x, b.empty() ? 0 : b.lo.y, b.empty() ? 0 : b.lo.z,
                            b.empty() ? -1 : b.hi.x, b.empty() ? -1 : b.hi.y, b.empty() ? -1 : b.hi.z};
  m.write_rows(m.dataset(s, "chunks/bounds"), H5T_NATIVE_DOUBLE, c.index, 1, 6, bounds);
  const auto acc = c.accumulator.state();
  m.write_rows(m.dataset(s, "chunks/accumulator"), H5T_NATIVE_INT64, c.index, 1, SideAccumulator::kStateWords, acc.data());
  // The data first, then the marker that makes it count.
  m.flush();
  m.state[st_committed + s] = static_cast<std::int64_t>(c.index + 1);
  m.state[st_samples + s] = static_cast<std::int64_t>(n0 + n);
  m.state[st_aggregates + s] = static_cast<std::int64_t>(a0 + na);
  m.write_state();
  m.flush();
  guard.ok = true;
}

namespace {
#pragma pack(push, 1)
struct FaceAgg {
  std::uint64_t face;
  double sum, weight, max;
  std::uint32_t count;
  bool operator<(const FaceAgg& o) const { return face < o.face; }
};
#pragma pack(pop)
}  // namespace

void RunFile::finish_side(Side which_side, const std::optional<VerifyResult>& verify, std::size_t memory, const std::string& tmp_dir) {
  const int s = static_cast<int>(which_side);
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
    std::vector<std::uint64_t> face(block);
    std::vector<double> sum(block), weight(block), mx(block);
    std::vector<std::uint32_t> count(block);
    for (std::uint64_t first = 0; first < total; first += block) {
      const std::size_t n = static_cast<std::size_t>(std::min<std::uint64_t>(block, total - first));
      read_chunk_faces(which_side, first, n, face, sum, weight, mx, count);
      for (std::size_t i = 0; i < n; ++i) sorter.push({face[i], sum[i], weight[i], mx[i], count[i]});
    }
    sorter.finish();
    const std::uint64_t faces = m.side[s].faces;
    FaceAgg next{};
    bool have = sorter.next(next);
    for (std::uint64_t first = 0; first < faces; first += block) {
      const std::size_t n = static_cast<std::size_t>(std::min<std::uint64_t>(block, faces - first));
      for (std::size_t i = 0; i < n; ++i) {
        if (have && next.face == first + i) {
          sum[i] = next.sum;
          weight[i] = next.weight;
          mx[i] = next.max;
          count[i] = next.count;
          have = sorter.next(next);
        } else {
          sum[i] = weight[i] = mx[i] = 0;
          count[i] = 0;
        }
      }
      m.write_rows(m.side[s].faces_sum, H5T_NATIVE_DOUBLE, first, n, 0, sum.data());
      m.write_rows(m.side[s].faces_weight, H5T_NATIVE_DOUBLE, first, n, 0, weight.data());
      m.write_rows(m.side[s].faces_max, H5T_NATIVE_DOUBLE, first, n, 0, mx.data());
      m.write_rows(m.side[s].faces_count, H5T_NATIVE_UINT32, first, n, 0, count.data());
    }
  }
  // The histogram of |e| over [0, max].
  {
    const double top = committed_accumulator(side_of(s)).stats().max;
    std::vector<std::uint64_t> counts(kHistogramBins, 0);
    std::vector<ExactSum> area(kHistogramBins);
    const std::uint64_t total = samples(side_of(s));
    SampleColumns b;
    const HistogramBinning binning(0.0, top, kHistogramBins);
    for (std::uint64_t first = 0; first < total; first += block) {
      const std::size_t n = static_cast<std::size_t>(std::min<std::uint64_t>(block, total - first));
      read_samples(side_of(s), first, n, b, Column::distance | Column::weight);
      for (std::size_t i = 0; i < n; ++i) {
        const std::size_t k = binning.bin(std::fabs(b.distance[i]));
        ++counts[k];
        area[k].add(b.weight[i]);
      }
    }
    std::vector<double> a(kHistogramBins), edges(kHistogramBins + 1);
    for (unsigned k = 0; k < kHistogramBins; ++k) a[k] = area[k].value();
    for (unsigned k = 0; k <= kHistogramBins; ++k) edges[k] = binning.edge(k);
    check(H5Dwrite(m.side[s].hist_counts, H5T_NATIVE_UINT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, counts.data()), path_, "histogram");
    check(H5Dwrite(m.side[s].hist_area, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, a.data()), path_, "histogram");
    check(H5Dwrite(m.side[s].hist_edges, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, edges.data()), path_, "histogram");
  }
  const double v[2] = {verify ? static_cast<double>(verify->samples) : -1.0, verify ? verify->max_abs_diff : -1.0};
  check(H5Dwrite(m.side[s].verify, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v), path_, "verify");
  m.flush();
  m.state[st_side_done + s] = 1;
  m.write_state();
  m.flush();
  guard.ok = true;
}

void RunFile::finish(const std::string& report) {
  Impl& m = *impl_;
  try {
    m.write_rows(m.report_ds, H5T_NATIVE_UINT8, 0, report.size(), 0, report.data());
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
  if (m.file.close() < 0) fail(path_, "close");
  m.writable = false;
  // Reopen read-only for what the caller may still ask.
  m.file = open_file(path_, H5F_ACC_RDONLY);
  if (!m.file.valid()) fail(path_, "reopen");
  m.open_datasets();
}

void RunFile::read_samples(Side which_side, std::uint64_t first, std::size_t n, SampleColumns& out, ColumnSet what) const {
  const int s = static_cast<int>(which_side);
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

std::vector<RunFile::ChunkInfo> RunFile::chunks(Side which_side) const {
  const int s = static_cast<int>(which_side);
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

void RunFile::read_faces(Side which_side, std::uint64_t first, std::size_t n, std::vector<double>& sum, std::vector<double>& weight,
                         std::vector<double>& max, std::vector<std::uint32_t>& count) const {
  const int s = static_cast<int>(which_side);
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

std::uint64_t RunFile::chunk_face_rows(Side side) const {
  return static_cast<std::uint64_t>(impl_->state[st_aggregates + static_cast<int>(side)]);
}

void RunFile::read_chunk_faces(Side which_side, std::uint64_t first, std::size_t n, std::vector<std::uint64_t>& face,
                               std::vector<double>& sum, std::vector<double>& weight, std::vector<double>& max,
                               std::vector<std::uint32_t>& count) const {
  const int s = static_cast<int>(which_side);
  const Impl& m = *impl_;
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

Histogram RunFile::histogram(Side which_side) const {
  const int s = static_cast<int>(which_side);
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
    }
  }
  return r;
}


}  // namespace metro
