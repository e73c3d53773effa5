#include "compare/vertex_pass.h"

#include <oneapi/tbb/blocked_range.h>
#include <oneapi/tbb/enumerable_thread_specific.h>
#include <oneapi/tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <numeric>

#include "metro/ingest/external_sort.h"
#include "metro/ingest/ingest.h"

namespace metro {
namespace {

// A triangle's corner: its position, its angle times its face's unit normal, its place.
// Packed: it is what the disk holds; read and written through memcpy only.
#pragma pack(push, 1)
struct CornerRec {
  std::uint64_t key;  // Morton code of the position
  double p[3];
  double n[3];
  std::uint32_t face;
  std::uint8_t corner;
  bool operator<(const CornerRec& o) const {
    if (key != o.key) return key < o.key;
    for (int a = 0; a < 3; ++a)
      if (p[a] != o.p[a]) return p[a] < o.p[a];
    if (face != o.face) return face < o.face;
    return corner < o.corner;
  }
};
#pragma pack(pop)

constexpr std::size_t kVerticesPerBatch = std::size_t(1) << 14;  // located at once, on all threads
constexpr std::size_t kVerticesPerBlock = 64;                    // a block of the engine

void push_corners(const StoredTriangle& t, const Box3& box, ExternalSorter<CornerRec>& corners) {
  const Vec3 u = cross(t.v[1] - t.v[0], t.v[2] - t.v[0]);
  const double len = norm(u);
  const Vec3 n = len > 0 ? u / len : Vec3{};
  for (int k = 0; k < 3; ++k) {
    const Vec3 a = t.v[(k + 1) % 3] - t.v[k], b = t.v[(k + 2) % 3] - t.v[k];
    const double angle = std::atan2(norm(cross(a, b)), dot(a, b));
    const Vec3 w = n * angle;
    CornerRec r;
    r.key = morton_key(t.v[k], box);
    for (int c = 0; c < 3; ++c) r.p[c] = t.v[k][c], r.n[c] = w[c];
    r.face = t.face;
    r.corner = static_cast<std::uint8_t>(k);
    corners.push(r);
  }
}

struct ThreadMaxima {
  std::unique_ptr<NearestIndex::Scratch> scratch;
  std::vector<double> error;
  std::vector<std::uint32_t> begin;  // 0, 1, ..., kVerticesPerBlock: a sample a "face"
  double max[3] = {0, 0, 0};
  std::uint64_t tested = 0;
};

// The batch's vertices (samples of weight 0, one a "face", with their pseudo-normals) on
// all threads, in blocks of kVerticesPerBlock consecutive vertices.
void locate_batch(const NearestIndex& index, SignFrom sign, double tile, const std::vector<Sample>& points,
                  const std::vector<Vec3>& normals, tbb::enumerable_thread_specific<ThreadMaxima>& tls) {
  const std::size_t n = points.size();
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, kVerticesPerBlock), [&](const tbb::blocked_range<std::size_t>& r) {
    ThreadMaxima& t = tls.local();
    for (std::size_t b0 = r.begin(); b0 < r.end(); b0 += kVerticesPerBlock) {
      const std::size_t m = std::min(kVerticesPerBlock, r.end() - b0);
      t.error.resize(m);
      // A vertex is a "face" of one sample, never larger than a tile: the engine reads no
      // triangle of the view.
      const SampleBlockView view{nullptr, m, points.data() + b0, t.begin.data(), normals.data() + b0, false, 0.0};
      index.signed_errors(view, sign, tile, *t.scratch, t.error.data(), t.tested);
      for (double e : t.error) {
        const int k = e > 0 ? SideAccumulator::positive : (e < 0 ? SideAccumulator::negative : SideAccumulator::zero);
        t.max[k] = std::max(t.max[k], std::fabs(e));
      }
    }
  });
}

}  // namespace

VertexMaxima evaluate_vertices(const TriangleStore& pivot, const Box3& box, const NearestIndex& index, SignFrom sign,
                               double tile, std::size_t memory, TempDir& tmp, const Control& ctl, const char* what) {
  ExternalSorter<CornerRec> corners(memory, tmp, "corners");
  std::vector<StoredTriangle> tris;
  ctl.begin(std::string(what) + ": vertices", pivot.size(), "faces");
  for_each_block(pivot, tris, [&](std::uint64_t first, const std::vector<StoredTriangle>& block) {
    for (const auto& t : block) push_corners(t, box, corners);
    ctl.update(first + block.size());
    ctl.check();
  });
  corners.finish();
  tbb::enumerable_thread_specific<ThreadMaxima> tls([&] {
    ThreadMaxima t;
    t.scratch = index.make_scratch();
    t.begin.resize(kVerticesPerBlock + 1);
    std::iota(t.begin.begin(), t.begin.end(), 0u);
    return t;
  });
  VertexMaxima out;
  std::vector<Sample> points;
  std::vector<Vec3> normals;
  CornerRec r, prev;
  bool have = corners.next(r);
  while (have) {
    // One vertex: the corners at one position, their contributions summed in order.
    prev = r;
    Vec3 n{r.n[0], r.n[1], r.n[2]};
    while ((have = corners.next(r)) && r.key == prev.key && r.p[0] == prev.p[0] && r.p[1] == prev.p[1] &&
           r.p[2] == prev.p[2])
      n = n + Vec3{r.n[0], r.n[1], r.n[2]};
    points.push_back({{prev.p[0], prev.p[1], prev.p[2]}, 0.0, -1, -1});
    normals.push_back(n);
    if (points.size() == kVerticesPerBatch || !have) {
      locate_batch(index, sign, tile, points, normals, tls);
      out.evaluated += points.size();
      points.clear();
      normals.clear();
      ctl.check();
    }
  }
  ctl.end();
  for (const ThreadMaxima& t : tls)
    for (int k = 0; k < 3; ++k) out.max[k] = std::max(out.max[k], t.max[k]);
  return out;
}

}  // namespace metro
