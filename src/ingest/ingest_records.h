#pragma once
// The records of the ingest's external sorts (ingest.cpp), packed: they are what the disk
// holds. Private to the ingest stage.

#include <cstdint>

namespace metro::detail {

#pragma pack(push, 1)
struct CornerRec {  // a face corner, by vertex
  std::uint32_t v;
  std::uint64_t fc;  // 3 * face + corner
  bool operator<(const CornerRec& o) const { return v != o.v ? v < o.v : fc < o.fc; }
};

struct FaceRec {  // a face of an indexed mesh in file order (the faces' spool)
  std::uint32_t v[3];
  // bit k: corner k dereferenced in the window (vertex_window.h); bit 3 + k: corner k is
  // its vertex's first reference in the file (the vertices renumbered, vertex_ranges.h)
  std::uint8_t in_window;
};
inline bool first_reference(const FaceRec& f, int k) { return f.in_window >> (3 + k) & 1; }

struct WeldRec {  // a soup corner, by position
  double p[3];
  std::uint64_t fc;
  bool operator<(const WeldRec& o) const {
    for (int k = 0; k < 3; ++k) {
      if (p[k] != o.p[k]) return p[k] < o.p[k];
    }
    return fc < o.fc;
  }
};

template <class T>
struct DerefRec {  // a corner with its vertex and coordinates, by face
  std::uint64_t fc;
  std::uint32_t v;
  T p[3];
  bool operator<(const DerefRec& o) const { return fc < o.fc; }
};

// One face around vertex v: v -> next -> prev -> v. Ordered by v alone: the stars' sort
// gathers each vertex's star, and one_star's figures do not depend on the order of a
// star's faces (topology.h), so the order within a star, which the sort leaves as its
// passes happen to (the same for the same input and budget), changes no bit.
struct StarRec {
  std::uint32_t v, next, prev, face;
  float n[3];  // unit normal of the face (0 if degenerate)
  bool operator<(const StarRec& o) const { return v < o.v; }
};

struct FeatureEnd {  // a feature edge a < b with a's coordinates, by b (the lengths' join)
  std::uint32_t b, a;
  double pa[3];
  bool operator<(const FeatureEnd& o) const { return b != o.b ? b < o.b : a < o.a; }
};

struct DupRec {  // a face's sorted vertex triple
  std::uint32_t a, b, c;
  bool operator<(const DupRec& o) const {
    if (a != o.a) return a < o.a;
    if (b != o.b) return b < o.b;
    return c < o.c;
  }
  bool operator==(const DupRec& o) const { return a == o.a && b == o.b && c == o.c; }
};

struct PairRec {  // two faces sharing an edge
  std::uint32_t f1, f2;
  std::uint8_t flags;  // bit 0: a two-face edge (orientation constraint), bit 1: same direction
  bool operator<(const PairRec& o) const {
    if (f1 != o.f1) return f1 < o.f1;
    if (f2 != o.f2) return f2 < o.f2;
    return flags < o.flags;
  }
};

#pragma pack(pop)

// Radix keys (radix_sort.h): each a prefix of its record's order. A corner's face corner
// is below 2^33 (kMaxFaces), so its upper 32 bits follow the vertex.
inline std::uint64_t radix_key(const CornerRec& r) { return std::uint64_t(r.v) << 32 | r.fc >> 1; }
template <class T>
std::uint64_t radix_key(const DerefRec<T>& r) {
  return r.fc;
}
inline std::uint64_t radix_key(const StarRec& r) { return std::uint64_t(r.v) << 32; }
inline std::uint64_t radix_key(const FeatureEnd& r) { return std::uint64_t(r.b) << 32 | r.a; }
inline std::uint64_t radix_key(const DupRec& r) { return std::uint64_t(r.a) << 32 | r.b; }
inline std::uint64_t radix_key(const PairRec& r) { return std::uint64_t(r.f1) << 32 | r.f2; }

}  // namespace metro::detail
