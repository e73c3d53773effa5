#pragma once
// What one face and one vertex's star tell about a mesh (ingest.cpp's passes 3 and 4): a
// face's records for the topology sorts and the store, with its area and volume; a star's
// edges, face pairs, feature length and manifoldness. Pure functions of their records, so
// that the passes run them on all threads. Private to the ingest stage.

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <functional>
#include <string>
#include <vector>

#include "metro/accumulate/exact_sum.h"
#include "metro/core/vec.h"
#include "metro/ingest/external_sort.h"
#include "metro/ingest/ingest.h"
#include "metro/ingest/union_find.h"
#include "ingest/ingest_records.h"
#include "ingest/store_impl.h"
#include "ingest/vertex_window.h"

namespace metro::detail {

// Length of the edge between vertices (ia, pa) and (ib, pb), computed in an order fixed
// by the indices so that every face sharing the edge gets the same bits.
inline double edge_length(std::uint32_t ia, const Vec3& pa, std::uint32_t ib, const Vec3& pb) {
  return ia < ib ? norm(pa - pb) : norm(pb - pa);
}

// Corner k's record of the face with vertices v[3] and unit normal n: the star of v[k]'s,
// for the stars' sort and the stars in memory alike. It carries no edge lengths: one_star
// needs a length only for a feature edge, and takes it from the positions (the stars in
// memory) or names the edge for the lengths' join (feature_lengths, ingest.cpp).
inline StarRec star_links(const std::uint32_t* v, int k, std::uint32_t face, const float* n) {
  StarRec st;
  st.v = v[k];
  st.next = v[(k + 1) % 3];
  st.prev = v[(k + 2) % 3];
  st.face = face;
  std::memcpy(st.n, n, sizeof st.n);
  return st;
}

// A face as the stars in memory keep it (stars_in_memory): its vertices and the unit
// normal that its star records would carry (0 if degenerate or with a repeated vertex).
struct StarFace {
  std::uint32_t v[3];
  float n[3];
};

// A face's records and the sums of some faces (pass 3). With `in_memory`, the face's
// StarFace there instead of its three star records.
// A face's duplicate key goes to the duplicates' sort only when its vertices are not
// distinct: the others' duplicates are counted in the stars (one_star).
template <class T>
struct FaceRecords {
  StarRec star[3];  // filled when the vertices are distinct and there is no in_memory
  bool distinct;    // three distinct vertices (else `dup` is for the sort)
  DupRec dup;
  SoupRec<T> soup;
};
struct FaceSums {
  ExactSum area2, volume6;
  std::uint64_t degenerate = 0;
};
template <class T>
inline void face_records(const DerefRec<T>* r, std::uint32_t face, const Vec3& origin, const Box3& box, bool soup,
                         FaceRecords<T>& out, FaceSums& sums, StarFace* in_memory = nullptr) {
  const std::uint32_t v[3] = {r[0].v, r[1].v, r[2].v};
  Vec3 p[3];
  for (int k = 0; k < 3; ++k)
    p[k] = {static_cast<double>(r[k].p[0]), static_cast<double>(r[k].p[1]), static_cast<double>(r[k].p[2])};
  const Vec3 c = cross(p[1] - p[0], p[2] - p[0]);
  const double c_len = norm(c);
  sums.area2.add(c_len);
  if (c.x == 0 && c.y == 0 && c.z == 0) ++sums.degenerate;
  sums.volume6.add(dot(p[0] - origin, cross(p[1] - origin, p[2] - origin)));
  const bool distinct = v[0] != v[1] && v[1] != v[2] && v[0] != v[2];
  float n[3] = {0, 0, 0};
  if (distinct && c_len > 0) {
    n[0] = static_cast<float>(c.x / c_len);
    n[1] = static_cast<float>(c.y / c_len);
    n[2] = static_cast<float>(c.z / c_len);
  }
  out.distinct = distinct;
  if (in_memory) {
    std::memcpy(in_memory->v, v, sizeof v);
    std::memcpy(in_memory->n, n, sizeof n);
  }
  for (int k = 0; k < 3 && distinct && !in_memory; ++k) out.star[k] = star_links(v, k, face, n);
  std::uint32_t sv[3] = {v[0], v[1], v[2]};
  std::sort(sv, sv + 3);
  out.dup = {sv[0], sv[1], sv[2]};
  if (soup) {
    out.soup.key = morton_key((p[0] + p[1] + p[2]) / 3.0, box);
    out.soup.face = face;
    for (int k = 0; k < 3; ++k)
      for (int a = 0; a < 3; ++a) out.soup.p[3 * k + a] = r[k].p[a];
  }
}

// The figures of the stars of some vertices (star_pass), summed exactly or counted, so
// that parts of them add up in any order.
struct StarSums {
  ExactSum feature;
  std::uint64_t edges = 0, misoriented = 0, boundary = 0, non_manifold_edges = 0, non_manifold_vertices = 0;
  std::uint64_t duplicates = 0;  // faces of three distinct vertices that an earlier one repeats
  std::vector<PairRec> pairs;  // in the stars' order
  // The feature edges a < b whose b the positions lacked, with a's coordinates: their
  // lengths are not in `feature` (the lengths' join, ingest.cpp).
  std::vector<FeatureEnd> features;
  void add(const StarSums& o) {
    feature.add(o.feature);
    edges += o.edges;
    misoriented += o.misoriented;
    boundary += o.boundary;
    non_manifold_edges += o.non_manifold_edges;
    non_manifold_vertices += o.non_manifold_vertices;
    duplicates += o.duplicates;
  }
};
struct StarUse {
  std::uint64_t key;  // (neighbour b) << 32 | face: unique in a star (a face's vertices are distinct)
  const float* n;
  bool out;  // v -> b
  std::uint32_t b() const { return static_cast<std::uint32_t>(key >> 32); }
  std::uint32_t face() const { return static_cast<std::uint32_t>(key); }
  bool operator<(const StarUse& o) const { return key < o.key; }
};

// Buffers one_star reuses (no allocation once they have grown).
struct StarBuffers {
  std::vector<StarUse> uses;
  std::vector<std::uint32_t> link;
  std::vector<std::uint64_t> tops;
};

// The star of vertex v (its faces' records, star[0, n), in any order): its edges to
// higher-numbered neighbours, their face pairs, whether v is manifold, and the duplicates
// of the faces whose lowest vertex it is (topology.cpp). The same figures and pairs for
// any order of the records: the edges' uses are sorted by (neighbour, face), a total
// order, before anything is counted.
// A feature edge's length (boundary, non-manifold or crease: the only edges whose length
// is needed) is added to out.feature from `pos`, by edge_length's expression, when pos
// holds its higher end (the stars in memory: every vertex), else the edge goes to
// out.features with v's coordinates. pos holds v.
struct Positions {  // vertices [lo, hi), at data[v - lo]; or a ring (star_window.h):
  const Vec3* data = nullptr;
  std::uint64_t lo = 0, hi = 0;
  const std::uint32_t* tags = nullptr;  // v at data[v & mask] when tags[v & mask] is v
  std::uint64_t mask = 0;
  bool has(std::uint64_t v) const { return tags ? tags[v & mask] == v : v >= lo && v < hi; }
  const Vec3& at(std::uint64_t v) const { return tags ? data[v & mask] : data[v - lo]; }
};
void one_star(const StarRec* star, std::size_t n, double cos_crease, StarBuffers& buf, StarSums& out,
              const Positions& pos);

// Bytes the stars in memory take for `faces` faces and `vertices` vertices (with the
// faces and the positions).
inline std::uint64_t stars_in_memory_bytes(std::uint64_t faces, std::uint64_t vertices) {
  return faces * (sizeof(StarFace) + 3 * sizeof(std::uint32_t)) + vertices * (sizeof(Vec3) + sizeof(std::uint64_t));
}
struct StarCensus {
  std::uint64_t max_faces = 0;  // the most faces at one vertex
  std::uint32_t busiest = 0;    // the first vertex with that many
  // Vertex v's star of `faces` faces, the stars met in vertex order.
  void add(std::uint64_t faces, std::uint32_t v) {
    if (faces > max_faces) {
      max_faces = faces;
      busiest = v;
    }
  }
  // Another set of stars' census, in any order: the lowest vertex among the busiest.
  void merge(const StarCensus& o) {
    if (o.max_faces > max_faces || (o.max_faces == max_faces && o.max_faces > 0 && o.busiest < busiest)) *this = o;
  }
};
// Every vertex's star from the faces and the positions in memory (pos[v], v < vertices: the
// coordinates the faces' corners carry): the records face_records gives the stars' sort, gathered by
// vertex (a counting sort), each star in face order. one_star's figures are sums and
// counts, its pairs sorted by its own keys, so that the order of a star's faces changes
// nothing. Blocks of vertices, each cut in parts run on all threads, a block's stars made
// while the previous block's pairs go to `pairs`, in vertex order (topology.cpp).
void stars_in_memory(const std::vector<StarFace>& faces, const Vec3* pos, std::size_t vertices, double cos_crease,
                     StarSums& total, StarCensus& census,
                     const std::function<void(const std::vector<PairRec>&)>& pairs);

// Every vertex's star from the stars' sort (records by vertex): blocks of whole stars,
// of about 32,768 records and spanning at most `reach` vertices, read in order, each cut
// in 16 parts (whatever the threads) settled on all threads, through a pipeline of three
// blocks (one read from the merge while another is settled and a third handed over). Each
// block has its own range of the vertex file `vertex_path`, slid over the block's vertices
// and `reach` more (the three ranges' memory about `range_bytes`), so that a feature
// edge whose higher end is there has its length at once. hand_over(part) gets each
// block's parts in order, the order of one thread, with their face pairs and the feature
// edges left for the lengths' join, then cleared; progress(records done) after each block.
void sorted_stars(ExternalSorter<StarRec>& stars, const std::string& vertex_path, std::size_t range_bytes,
                  double cos_crease, StarSums& total, StarCensus& census,
                  const std::function<void(StarSums&)>& hand_over, const std::function<void(std::uint64_t)>& progress);

// The feature edges a < b whose higher end their stars' positions lacked (by b, from their
// finished sort): each one's length, edge_length(a, pa, b, pb), from a's coordinates in
// its record and b's read from the vertex file in order of b, into `sum` (exact: the same
// bits as the lengths added in any other order); progress(edges done) now and then.
void feature_lengths(ExternalSorter<FeatureEnd>& features, const std::string& vertex_path, ExactSum& sum,
                     const std::function<void(std::uint64_t)>& progress);

// The records of a finished sort equal to the one before them.
std::uint64_t repeats(ExternalSorter<DupRec>& sorted);

// The components' and the orientations' union-finds over the faces, from face pairs in any
// order (union_find.h).
struct FaceUnions {
  UnionFind components;
  ParityUnionFind orientation;
  FaceUnions(std::uint64_t faces, std::size_t bytes_each, TempDir& tmp)
      : components(faces, bytes_each, tmp, "components"), orientation(faces, bytes_each, tmp, "orientation") {}
  void add(const PairRec& p) {
    components.unite(p.f1, p.f2);
    if (p.flags & 1) orientation.unite(p.f1, p.f2, (p.flags & 2) != 0);
  }
  void report(MeshStats& stats) {
    stats.components = components.count_roots();
    stats.orientable = orientation.consistent();
  }
};

// The face pairs of a finished sort into the union-finds.
void unite_pairs(ExternalSorter<PairRec>& pairs, FaceUnions& unions,
                 const std::function<void(std::uint64_t)>& progress);

}  // namespace metro::detail
