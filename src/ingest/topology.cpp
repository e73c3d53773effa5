#include "ingest/topology.h"

#include <cmath>

namespace metro::detail {

namespace {

// A vertex is manifold when the link of its star (one edge prev-next per face) is a
// single path or cycle: no neighbour in more than two faces, and connected.
bool star_is_fan(const StarRec* star, std::size_t n, std::vector<std::uint32_t>& nodes) {
  nodes.clear();
  for (std::size_t q = 0; q < n; ++q) {
    nodes.push_back(star[q].next);
    nodes.push_back(star[q].prev);
  }
  std::sort(nodes.begin(), nodes.end());
  for (std::size_t i = 0; i + 2 < nodes.size(); ++i)
    if (nodes[i] == nodes[i + 2]) return false;  // in three faces or more
  nodes.erase(std::unique(nodes.begin(), nodes.end()), nodes.end());
  // Connectivity of the link graph: a small union-find over the neighbours.
  std::vector<std::uint32_t> up(nodes.size());
  for (std::size_t i = 0; i < up.size(); ++i) up[i] = static_cast<std::uint32_t>(i);
  auto id = [&](std::uint32_t x) {
    return static_cast<std::uint32_t>(std::lower_bound(nodes.begin(), nodes.end(), x) - nodes.begin());
  };
  auto find = [&](std::uint32_t x) {
    while (up[x] != x) x = up[x] = up[up[x]];
    return x;
  };
  std::size_t sets = nodes.size();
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
void one_star(const StarRec* star, std::size_t n, double cos_crease, std::vector<StarUse>& uses,
              std::vector<std::uint32_t>& link, StarSums& out) {
  const std::uint32_t v = star[0].v;
  uses.clear();
  for (std::size_t q = 0; q < n; ++q) {
    const StarRec& r = star[q];
    if (r.next > v) uses.push_back({r.next, r.face, true, r.n, r.len_next});
    if (r.prev > v) uses.push_back({r.prev, r.face, false, r.n, r.len_prev});
  }
  std::sort(uses.begin(), uses.end());
  for (std::size_t i = 0; i < uses.size();) {
    std::size_t j = i;
    while (j < uses.size() && uses[j].b == uses[i].b) ++j;
    const std::size_t k = j - i;
    ++out.edges;
    // A directed edge used more than once: faces wound against each other there.
    std::size_t outs = 0;
    for (std::size_t m = i; m < j; ++m) outs += uses[m].out;
    out.misoriented += (outs >= 2) + (k - outs >= 2);
    if (k == 1) {
      ++out.boundary;
      out.feature.add(uses[i].len);
    } else if (k == 2) {
      const StarUse& a = uses[i];
      const StarUse& b = uses[i + 1];
      const bool same = a.out == b.out;
      out.pairs.push_back(
          {std::min(a.face, b.face), std::max(a.face, b.face), static_cast<std::uint8_t>(1 | (same ? 2 : 0))});
      double la = std::sqrt(double(a.n[0]) * a.n[0] + double(a.n[1]) * a.n[1] + double(a.n[2]) * a.n[2]);
      double lb = std::sqrt(double(b.n[0]) * b.n[0] + double(b.n[1]) * b.n[1] + double(b.n[2]) * b.n[2]);
      if (la > 0 && lb > 0) {
        double cosang = (double(a.n[0]) * b.n[0] + double(a.n[1]) * b.n[1] + double(a.n[2]) * b.n[2]) / (la * lb);
        if (same) cosang = -cosang;  // opposite windings: compare the normals of a consistent orientation
        if (cosang <= cos_crease) out.feature.add(a.len);
      }
    } else {
      ++out.non_manifold_edges;
      out.feature.add(uses[i].len);
      for (std::size_t m = i + 1; m < j; ++m)
        out.pairs.push_back({std::min(uses[i].face, uses[m].face), std::max(uses[i].face, uses[m].face), 0});
    }
    i = j;
  }
  if (!star_is_fan(star, n, link)) ++out.non_manifold_vertices;
}

}  // namespace metro::detail
