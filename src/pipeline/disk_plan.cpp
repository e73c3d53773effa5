// The scratch directory's disk plan (disk_plan.h).

#include "metro/pipeline/disk_plan.h"

#include <sys/statvfs.h>

#include <algorithm>
#include <cstdlib>

#include "compare/vertex_pass.h"
#include "metro/core/error.h"
#include "metro/index/nearest_index.h"
#include "metro/index/segment_index.h"
#include "metro/ingest/feature_edges.h"
#include "metro/ingest/ingest.h"
#include "metro/core/parse_number.h"
#include "metro/core/temp_dir.h"
#include "metro/io/mesh_reader.h"

namespace metro {

namespace {

// Bytes a triangle of the file takes at least, about, for formats whose header declares
// no count (an estimate that errs towards more faces).
double bytes_per_face(MeshFormat f) {
  switch (f) {
    case MeshFormat::obj:
      return 30;  // "v x y z" half a line a face, "f i j k"
    case MeshFormat::stl_ascii:
      return 150;  // a facet's seven lines
    case MeshFormat::inventor:
      return 30;
    case MeshFormat::raw_text:
      return 60;  // nine numbers
    case MeshFormat::raw_binary:
      return 36;  // nine floats
    default:
      return 19;  // binary PLY: 13 bytes a face, 12 a vertex, a vertex for two faces
  }
}

// What each stage keeps on disk, in bytes a face (the records of src/ingest and of the
// sides, packed structs, counted as if their runs did not compress): the ingest at its
// peak, the faces' pass (a face's stars 3 x 28, or, when its vertices are not distinct,
// its duplicate key 12; the faces' spool 13 and the vertex file, 24 a vertex, a vertex for
// two faces, kept for the feature edges' lengths; the store's sort 48 or 84); the store's
// file (40 or 76); the bricks' sort and file: runs of store places, not faces (20 bytes a
// run in the sort, 12 in the file; 0.01 to 0.15 runs a face measured, counted as 0.25 a
// face, twice while the sort's runs are merged into the file). The vertex pass beyond its
// table streams the store: it spills the vertices its window cannot hold (records of 64
// bytes, counted as one a vertex of the header's count, which typical meshes stay well
// below and a fan of long faces can pass: compare/vertex_stream.h) and with bricks sorts
// its welded vertices (56 bytes each).
constexpr double kFacePass = 109, kVertexSpill = 64, kVertexRecord = 56;
// Beyond the records: sort buffers not yet given back, a 64 KiB grain a run, the samples'
// errors spilled without a run file (16 bytes a sample).
constexpr double kMargin = 1.1;
double sort_bytes(const MeshEstimate& m) {  // the store's sort
  return m.float_coords ? 48 : 84;
}
double store_bytes(const MeshEstimate& m) {  // the store's file
  return m.float_coords ? 40 : 76;
}
double brick_bytes(const MeshEstimate&) {
  return 20 * 0.25 * 2;
}

// The ingest of m under the plan: everything on disk once its sorts exceed their share
// (the stars' sort, when they are not made in memory, or the whole).
double ingest_bytes(const MeshEstimate& m, const MemoryPlan& plan) {
  const double f = static_cast<double>(m.faces);
  const double peak = (kFacePass + sort_bytes(m)) * f;
  return peak > static_cast<double>(plan.ingest) || ingest_sorts_stars(m.faces, m.vertices, plan.ingest) ? peak : 0.0;
}
double store_on_disk(const MeshEstimate& m, const MemoryPlan& plan) {
  const double s = store_bytes(m) * static_cast<double>(m.faces);
  return s > static_cast<double>(plan.store_in_memory) ? s : 0.0;
}
// A side with pivot p against reference r: its vertex sort and r's bricks.
double side_bytes(const MeshEstimate& p, const MeshEstimate& r, const MemoryPlan& plan) {
  const double fp = static_cast<double>(p.faces), fr = static_cast<double>(r.faces);
  double b = 0;
  const bool bricks = !index_fits_in_memory(r.faces, plan.index);
  const double vertices = std::min(static_cast<double>(p.vertices), 3 * fp);
  if (!vertices_fit_in_memory(p.faces, vertex_pass_memory(plan, bricks)))
    b += (kVertexSpill + (bricks ? kVertexRecord : 0)) * vertices;
  if (bricks) b += brick_bytes(r) * fr;
  return b;
}

// --feature-edges, a side with pivot p against reference r (compare/feature_side.cpp):
// the edges' sort of each mesh past its share (3 half-edges a face), with -s each mesh's
// edges kept for the other side (48 bytes an edge, counted as if every edge, 1.5 a face,
// were a feature), and when r's edges could outgrow the index's share, the pivot's
// samples in two files (88 bytes a sample, counted as one an edge of p).
double feature_bytes(const MeshEstimate& p, const MeshEstimate& r, bool symmetric, const MemoryPlan& plan) {
  const double fp = static_cast<double>(p.faces), fr = static_cast<double>(r.faces);
  const double sort_share = 4.0 * static_cast<double>(plan.chunk);
  auto sort = [&](double f) {
    const double b = 3 * f * static_cast<double>(feature_record_bytes());
    return b > sort_share ? b : 0.0;
  };
  const double keep = symmetric ? 48 * 1.5 : 0.0;
  const bool parts = 1.5 * fr * static_cast<double>(SegmentIndex::kBytesPerSegment) > static_cast<double>(plan.index);
  return std::max(sort(fr), sort(fp)) + keep * (fp + fr) + (parts ? 2 * 88 * 1.5 * fp : 0.0);
}

std::string gb(double bytes) {
  char s[32];
  std::snprintf(s, sizeof s, "%.1f GB", bytes / 1e9);
  return s;
}

}  // namespace

MeshEstimate estimate_mesh(const std::string& path) {
  MeshEstimate m;
  m.path = path;
  const std::unique_ptr<MeshReader> r = open_mesh(path);
  m.float_coords = r->declared_float();
  m.faces = r->declared_faces();
  m.vertices = r->declared_vertices();
  if (m.faces == 0 && r->format() != MeshFormat::ply_ascii && r->format() != MeshFormat::ply_binary_little_endian &&
      r->format() != MeshFormat::ply_binary_big_endian && r->format() != MeshFormat::off) {
    m.faces = static_cast<std::uint64_t>(static_cast<double>(r->bytes_total()) / bytes_per_face(r->format()));
    m.from_size = true;
  }
  if (m.vertices == 0) m.vertices = 3 * m.faces;
  return m;
}

DiskPlan plan_compare_disk(const MeshEstimate& a, const MeshEstimate& b, bool symmetric, const MemoryPlan& plan,
                           bool feature_edges) {
  const double stores = store_on_disk(a, plan) + store_on_disk(b, plan);
  struct Phase {
    double bytes;
    std::string what;
  } phases[] = {
      {ingest_bytes(a, plan), "reading " + a.path},
      {store_on_disk(a, plan) + ingest_bytes(b, plan), "reading " + b.path},
      {stores + side_bytes(a, b, plan), "the forward side"},
      {symmetric ? stores + side_bytes(b, a, plan) : 0.0, "the backward side"},
      {feature_edges ? stores + feature_bytes(a, b, symmetric, plan) : 0.0, "the forward side's feature edges"},
      {feature_edges && symmetric ? stores + feature_bytes(b, a, symmetric, plan) : 0.0,
       "the backward side's feature edges"},
  };
  const Phase* top = std::max_element(std::begin(phases), std::end(phases),
                                      [](const Phase& x, const Phase& y) { return x.bytes < y.bytes; });
  DiskPlan d;
  d.bytes = static_cast<std::uint64_t>(kMargin * top->bytes);
  d.detail = top->what + " (" + std::to_string(a.faces) + " and " + std::to_string(b.faces) + " faces" +
             (a.from_size || b.from_size ? ", estimated from the files' sizes" : "") + ", out of core under " +
             format_size(plan.total) + ")";
  return d;
}

DiskPlan plan_stats_disk(const MeshEstimate& m, std::uint64_t ingest, std::uint64_t total) {
  const double peak = kFacePass * static_cast<double>(m.faces);  // (no store)
  DiskPlan d;
  d.bytes = peak > static_cast<double>(ingest) || ingest_sorts_stars(m.faces, m.vertices, ingest)
                ? static_cast<std::uint64_t>(kMargin * peak)
                : 0;
  d.detail = "reading " + m.path + " (" + std::to_string(m.faces) + " faces" + (m.from_size ? ", estimated" : "") +
             ", out of core under " + format_size(total) + ")";
  return d;
}

std::uint64_t free_bytes(const std::string& dir) {
  if (const char* t = std::getenv("METRO_TEST_FREE_BYTES")) {
    std::uint64_t v = 0;
    if (parse_uint64(t, v)) return v;
  }
  struct statvfs s {};
  if (::statvfs(dir.c_str(), &s) != 0) return ~std::uint64_t(0);  // (unknown: no check)
  return static_cast<std::uint64_t>(s.f_bavail) * s.f_frsize;
}

void check_disk(const std::string& dir, const DiskPlan& plan) {
  if (plan.bytes == 0) return;
  const std::uint64_t free = free_bytes(dir);
  if (free >= plan.bytes) return;
  // (named by the directory the user gave or the default one: dir is a private one in it)
  const std::string::size_type slash = dir.find_last_of('/');
  const std::string shown = slash == std::string::npos ? "." : slash == 0 ? "/" : dir.substr(0, slash);
  throw IoError(shown + ": " + gb(static_cast<double>(free)) + " free, and the temporary files need about " +
                gb(static_cast<double>(plan.bytes)) + " at their peak, " + plan.detail +
                ": free some space there or give --tmp-dir another disk");
}

}  // namespace metro
