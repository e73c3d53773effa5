#include "ingest/topology.h"

#include <oneapi/tbb/enumerable_thread_specific.h>
#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/parallel_invoke.h>
#include <oneapi/tbb/parallel_pipeline.h>

#include <cmath>
#include <memory>

#include "metro/core/error.h"

namespace metro::detail {

namespace {

// The stars of at most kSmallStar faces (nearly all of them) on the stack, with linear
// searches: the same answers as the sorts and binary searches of larger ones.
constexpr std::size_t kSmallStar = 24;

// Sorts a[0, m) by operator<, for the few elements of a small star.
template <class T>
void insertion_sort(T* a, std::size_t m) {
  for (std::size_t i = 1; i < m; ++i) {
    const T x = a[i];
    std::size_t j = i;
    for (; j > 0 && x < a[j - 1]; --j) a[j] = a[j - 1];
    a[j] = x;
  }
}

// star_is_fan of a small star: each neighbour's number in order of first appearance, its
// uses counted (more than two: not a fan), and the link's union-find over those numbers.
bool small_star_is_fan(const StarRec* star, std::size_t n) {
  std::uint32_t nb[2 * kSmallStar];
  std::uint8_t uses[2 * kSmallStar], up[2 * kSmallStar];
  std::size_t m = 0;
  auto id = [&](std::uint32_t x) {
    for (std::size_t i = 0; i < m; ++i)
      if (nb[i] == x) return i;
    nb[m] = x;
    uses[m] = 0;
    up[m] = static_cast<std::uint8_t>(m);
    return m++;
  };
  auto find = [&](std::size_t x) {
    while (up[x] != x) x = up[x] = up[up[x]];
    return x;
  };
  std::size_t sets = 0;
  for (std::size_t q = 0; q < n; ++q) {
    const std::size_t before = m;
    const std::size_t a = id(star[q].next), b = id(star[q].prev);
    sets += m - before;
    if (++uses[a] > 2 || ++uses[b] > 2) return false;  // in three faces or more
    const std::size_t ra = find(a), rb = find(b);
    if (ra != rb) {
      up[std::max(ra, rb)] = static_cast<std::uint8_t>(std::min(ra, rb));
      --sets;
    }
  }
  return sets == 1;
}

// A vertex is manifold when the link of its star (one edge prev-next per face) is a
// single path or cycle: no neighbour in more than two faces, and connected. `buf` holds
// the sorted neighbours, then their union-find (no allocation once it has grown).
bool star_is_fan(const StarRec* star, std::size_t n, std::vector<std::uint32_t>& buf) {
  if (n <= kSmallStar) return small_star_is_fan(star, n);
  buf.clear();
  for (std::size_t q = 0; q < n; ++q) {
    buf.push_back(star[q].next);
    buf.push_back(star[q].prev);
  }
  std::sort(buf.begin(), buf.end());
  for (std::size_t i = 0; i + 2 < buf.size(); ++i)
    if (buf[i] == buf[i + 2]) return false;  // in three faces or more
  const std::size_t m = static_cast<std::size_t>(std::unique(buf.begin(), buf.end()) - buf.begin());
  // Connectivity of the link graph: a small union-find over the neighbours, at buf[m, 2m).
  buf.resize(2 * m);
  std::uint32_t* up = buf.data() + m;
  for (std::size_t i = 0; i < m; ++i) up[i] = static_cast<std::uint32_t>(i);
  auto id = [&](std::uint32_t x) {
    return static_cast<std::uint32_t>(std::lower_bound(buf.data(), buf.data() + m, x) - buf.data());
  };
  auto find = [&](std::uint32_t x) {
    while (up[x] != x) x = up[x] = up[up[x]];
    return x;
  };
  std::size_t sets = m;
  for (std::size_t q = 0; q < n; ++q) {
    std::uint32_t a = find(id(star[q].next)), b = find(id(star[q].prev));
    if (a != b) {
      up[std::max(a, b)] = std::min(a, b);
      --sets;
    }
  }
  return sets == 1;
}

}  // namespace

// The star of vertex v (its faces' records, star[0, n)): its edges to higher-numbered
// neighbours, their face pairs, and whether v is manifold.
void one_star(const StarRec* star, std::size_t n, double cos_crease, StarBuffers& buf, StarSums& out,
              const Positions& pos) {
  const std::uint32_t v = star[0].v;
  if (!pos.has(v)) throw InternalError("a star's vertex outside its positions");
  const Vec3& pv = pos.at(v);
  // Feature edge (v, b), b > v: edge_length(v, pv, b, pb), or with pv for the join.
  auto feature = [&](const StarUse& u) {
    if (pos.has(u.b())) out.feature.add(norm(pv - pos.at(u.b())));
    else out.features.push_back({u.b(), v, {pv.x, pv.y, pv.z}});
  };
  std::vector<StarUse>& uses = buf.uses;
  uses.clear();
  for (std::size_t q = 0; q < n; ++q) {
    const StarRec& r = star[q];
    if (r.next > v) uses.push_back({std::uint64_t(r.next) << 32 | r.face, r.n, true});
    if (r.prev > v) uses.push_back({std::uint64_t(r.prev) << 32 | r.face, r.n, false});
  }
  if (uses.size() <= 2 * kSmallStar) insertion_sort(uses.data(), uses.size());
  else std::sort(uses.begin(), uses.end());
  for (std::size_t i = 0; i < uses.size();) {
    std::size_t j = i;
    while (j < uses.size() && uses[j].b() == uses[i].b()) ++j;
    const std::size_t k = j - i;
    ++out.edges;
    // A directed edge used more than once: faces wound against each other there.
    std::size_t outs = 0;
    for (std::size_t m = i; m < j; ++m) outs += uses[m].out;
    out.misoriented += (outs >= 2) + (k - outs >= 2);
    if (k == 1) {
      ++out.boundary;
      feature(uses[i]);
    } else if (k == 2) {
      const StarUse& a = uses[i];
      const StarUse& b = uses[i + 1];
      const bool same = a.out == b.out;
      out.pairs.push_back(
          {std::min(a.face(), b.face()), std::max(a.face(), b.face()), static_cast<std::uint8_t>(1 | (same ? 2 : 0))});
      double la = std::sqrt(double(a.n[0]) * a.n[0] + double(a.n[1]) * a.n[1] + double(a.n[2]) * a.n[2]);
      double lb = std::sqrt(double(b.n[0]) * b.n[0] + double(b.n[1]) * b.n[1] + double(b.n[2]) * b.n[2]);
      if (la > 0 && lb > 0) {
        double cosang = (double(a.n[0]) * b.n[0] + double(a.n[1]) * b.n[1] + double(a.n[2]) * b.n[2]) / (la * lb);
        if (same) cosang = -cosang;  // opposite windings: compare the normals of a consistent orientation
        if (cosang <= cos_crease) feature(a);
      }
    } else {
      ++out.non_manifold_edges;
      feature(uses[i]);
      for (std::size_t m = i + 1; m < j; ++m)
        out.pairs.push_back({std::min(uses[i].face(), uses[m].face()), std::max(uses[i].face(), uses[m].face()), 0});
    }
    i = j;
  }
  if (!star_is_fan(star, n, buf.link)) ++out.non_manifold_vertices;
  // Two faces are duplicates when they have the same three vertices: both are in the star
  // of the lowest, v, with the same other two, whatever their order.
  std::vector<std::uint64_t>& tops = buf.tops;
  tops.clear();
  for (std::size_t q = 0; q < n; ++q)
    if (star[q].next > v && star[q].prev > v)
      tops.push_back(std::uint64_t(std::min(star[q].next, star[q].prev)) << 32 | std::max(star[q].next, star[q].prev));
  if (tops.size() <= kSmallStar) insertion_sort(tops.data(), tops.size());
  else std::sort(tops.begin(), tops.end());
  for (std::size_t i = 1; i < tops.size(); ++i) out.duplicates += tops[i] == tops[i - 1];
}

void sorted_stars(ExternalSorter<StarRec>& stars, const std::string& vertex_path, std::size_t range_bytes,
                  double cos_crease, StarSums& total, StarCensus& census,
                  const std::function<void(StarSums&)>& hand_over, const std::function<void(std::uint64_t)>& progress) {
  constexpr std::size_t kBlock = std::size_t(1) << 15, kParts = 16;
  // Blocks in flight: one read from the merge while another's stars are settled and a
  // third handed over (the first and last stages in block order, one block at a time).
  constexpr std::size_t kTokens = 3;
  const std::uint64_t reach =
      std::clamp<std::uint64_t>(range_bytes / (2 * kTokens * sizeof(Vec3)), 4096, 1 << 16);
  struct Block {
    std::vector<StarRec> recs;
    std::vector<std::size_t> starts;  // of the block's stars, and its end
    StarSums parts[kParts];
    std::unique_ptr<VertexRange> range;  // its own: the next block's slides while this one reads
  };
  std::vector<Block> blocks(kTokens);
  for (Block& b : blocks) b.range = std::make_unique<VertexRange>(vertex_path);
  tbb::enumerable_thread_specific<StarBuffers> buffers;
  std::uint64_t done = 0, taken = 0;
  StarRec s;
  bool have = stars.next(s);
  auto read = [&](tbb::flow_control& fc) -> Block* {
    if (!have) {
      fc.stop();
      return nullptr;
    }
    Block* b = &blocks[taken++ % kTokens];
    b->recs.clear();
    b->starts.clear();
    // Whole stars, until the block is full or spans `reach` vertices.
    const std::uint64_t first = s.v;
    b->range->slide(first, first + 2 * reach);
    while (have && ((b->recs.size() < kBlock && s.v < first + reach) || s.v == b->recs.back().v)) {
      if (b->recs.empty() || s.v != b->recs.back().v) b->starts.push_back(b->recs.size());
      b->recs.push_back(s);
      have = stars.next(s);
    }
    b->starts.push_back(b->recs.size());
    return b;
  };
  auto settle = [&](Block* b) {
    const std::size_t n = b->starts.size() - 1;
    const Positions pos{b->range->data(), b->range->lo(), b->range->hi()};
    tbb::parallel_for(std::size_t(0), kParts, [&](std::size_t part) {
      StarBuffers& buf = buffers.local();
      for (std::size_t q = n * part / kParts; q < n * (part + 1) / kParts; ++q)
        one_star(&b->recs[b->starts[q]], b->starts[q + 1] - b->starts[q], cos_crease, buf, b->parts[part], pos);
    });
    return b;
  };
  auto give = [&](Block* b) {
    const std::size_t n = b->starts.size() - 1;
    for (std::size_t q = 0; q < n; ++q)
      census.add(b->starts[q + 1] - b->starts[q], b->recs[b->starts[q]].v);
    for (StarSums& part : b->parts) {
      hand_over(part);
      part.pairs.clear();
      part.features.clear();
    }
    done += b->recs.size();
    progress(done);
  };
  tbb::parallel_pipeline(kTokens, tbb::make_filter<void, Block*>(tbb::filter_mode::serial_in_order, read) &
                                      tbb::make_filter<Block*, Block*>(tbb::filter_mode::parallel, settle) &
                                      tbb::make_filter<Block*, void>(tbb::filter_mode::serial_in_order, give));
  for (const Block& b : blocks)
    for (const StarSums& part : b.parts) total.add(part);
}

void stars_in_memory(const std::vector<StarFace>& faces, const Vec3* pos, std::size_t vertices, double cos_crease,
                     StarSums& total, StarCensus& census,
                     const std::function<void(const std::vector<PairRec>&)>& pairs) {
  auto distinct = [](const StarFace& f) { return f.v[0] != f.v[1] && f.v[1] != f.v[2] && f.v[0] != f.v[2]; };
  // Vertex v's faces, in face order: at[start[v], start[v + 1]).
  const std::size_t nv = vertices;
  std::vector<std::uint64_t> start(nv + 1, 0);
  for (const StarFace& f : faces)
    if (distinct(f))
      for (int k = 0; k < 3; ++k) ++start[f.v[k] + 1];
  for (std::size_t v = 0; v < nv; ++v) start[v + 1] += start[v];
  std::vector<std::uint32_t> at(start[nv]);
  for (std::size_t f = 0; f < faces.size(); ++f)
    if (distinct(faces[f]))
      for (int k = 0; k < 3; ++k) at[start[faces[f].v[k]]++] = static_cast<std::uint32_t>(f);
  for (std::size_t v = nv; v > 0; --v) start[v] = start[v - 1];
  start[0] = 0;
  for (std::size_t v = 0; v < nv; ++v)
    census.add(start[v + 1] - start[v], static_cast<std::uint32_t>(v));
  constexpr std::size_t kBlock = std::size_t(1) << 16, kParts = 16;  // vertices; parts of a block
  struct Buffers {
    std::vector<StarRec> star;
    StarBuffers one;
  };
  tbb::enumerable_thread_specific<Buffers> buffers;
  // Two sets of parts: a block's stars are made while the previous block's face pairs go
  // to `pairs` (the union-finds, on one thread), in block order.
  StarSums parts[2][kParts];
  auto make = [&](std::size_t b0, StarSums* out) {
    const std::size_t b1 = std::min(nv, b0 + kBlock);
    tbb::parallel_for(std::size_t(0), kParts, [&](std::size_t part) {
      Buffers& b = buffers.local();
      for (std::size_t v = b0 + (b1 - b0) * part / kParts; v < b0 + (b1 - b0) * (part + 1) / kParts; ++v) {
        if (start[v] == start[v + 1]) continue;
        b.star.clear();
        for (std::uint64_t q = start[v]; q < start[v + 1]; ++q) {
          const std::uint32_t face = at[q];
          const StarFace& f = faces[face];
          b.star.push_back(star_links(f.v, f.v[0] == v ? 0 : f.v[1] == v ? 1 : 2, face, f.n));
        }
        // (In face order, not sorted as the external sort gives them: one_star's figures
        // and pairs do not depend on the order of a star's faces.)
        one_star(b.star.data(), b.star.size(), cos_crease, b.one, out[part], Positions{pos, 0, nv});
      }
    });
  };
  auto hand_over = [&](StarSums* out) {
    for (std::size_t part = 0; part < kParts; ++part) {
      pairs(out[part].pairs);
      out[part].pairs.clear();
    }
  };
  int cur = 0;
  for (std::size_t b0 = 0; b0 < nv; b0 += kBlock, cur ^= 1) {
    if (b0 == 0)
      make(b0, parts[cur]);
    else
      tbb::parallel_invoke([&] { make(b0, parts[cur]); }, [&] { hand_over(parts[cur ^ 1]); });
  }
  hand_over(parts[cur ^ 1]);
  for (const StarSums* set : {parts[0], parts[1]})
    for (std::size_t part = 0; part < kParts; ++part) total.add(set[part]);
}

void feature_lengths(ExternalSorter<FeatureEnd>& features, const std::string& vertex_path, ExactSum& sum,
                     const std::function<void(std::uint64_t)>& progress) {
  VertexRange higher(vertex_path);
  constexpr std::uint64_t kAhead = std::uint64_t(1) << 13;  // vertices read at once (192 KiB)
  FeatureEnd e;
  for (std::uint64_t done = 1; features.next(e); ++done) {
    if (e.b < higher.lo() || e.b >= higher.hi()) higher.slide(e.b, std::uint64_t(e.b) + kAhead);
    sum.add(norm(Vec3{e.pa[0], e.pa[1], e.pa[2]} - higher.data()[e.b - higher.lo()]));
    if ((done & 0xfffff) == 0) progress(done);
  }
}

std::uint64_t repeats(ExternalSorter<DupRec>& sorted) {
  std::uint64_t n = 0;
  DupRec d, last{};
  bool have = false;
  while (sorted.next(d)) {
    if (have && d == last) ++n;
    last = d;
    have = true;
  }
  return n;
}

void unite_pairs(ExternalSorter<PairRec>& pairs, FaceUnions& unions,
                 const std::function<void(std::uint64_t)>& progress) {
  PairRec p;
  std::uint64_t done = 0;
  while (pairs.next(p)) {
    unions.add(p);
    if ((++done & 0xfffff) == 0) progress(done);
  }
}

}  // namespace metro::detail
