#include "compare/face_bounds.h"

#include <algorithm>
#include <cmath>

#include "metro/accumulate/side_stats.h"
#include "metro/index/certified_distance.h"

namespace metro {

std::uint32_t FaceBounder::candidate(const NearestHit& hit) {
  if (!cands_.empty() && cands_.back().face == hit.face) return static_cast<std::uint32_t>(cands_.size() - 1);
  for (std::size_t i = 0; i < cands_.size(); ++i)
    if (cands_[i].face == hit.face) return static_cast<std::uint32_t>(i);
  cands_.push_back({hit.face, certify(index_.triangle(hit, scratch_)), hit});
  return static_cast<std::uint32_t>(cands_.size() - 1);
}

double FaceBounder::corners_bound(const Vec3* corners, const std::uint32_t* c, std::size_t nc, std::uint32_t& best) const {
  double u = INFINITY;
  best = c[0];
  for (std::size_t j = 0; j < nc; ++j) {
    const CertifiedTriangle& g = cands_[c[j]].tri;
    double m = 0;
    for (int i = 0; i < 3 && m < u; ++i) m = std::max(m, distance_upper(corners[i], g));
    if (m < u) {
      u = m;
      best = c[j];
    }
  }
  return u;
}

namespace {

// a + b for a, b >= 0, rounded up (fl(a + b) >= (a + b)(1 - u); the product adds another
// 1 - u at most, and 1e-15 > 3u).
double add_up(double a, double b) { return (a + b) * (1 + 1e-15); }

double farthest2(const Vec3* corners, const Vec3& x) {
  double m = 0;
  for (int i = 0; i < 3; ++i) {
    const Vec3 d = corners[i] - x;
    m = std::max(m, dot(d, d));
  }
  return m;
}

// Half the longest edge: no point is nearer than that to all of the corners (a heuristic
// cut of the search for the best point; the bound of any point is certified).
double half_longest_edge(const Vec3* c) {
  return 0.5 * std::sqrt(std::max({norm2(c[1] - c[0]), norm2(c[2] - c[1]), norm2(c[0] - c[2])}));
}

}  // namespace

double FaceBounder::point_bound(const Vec3* corners, const Vec3& x, const CertifiedTriangle& g) {
  double r = 0;
  for (int i = 0; i < 3; ++i) r = std::max(r, certified::upper_through(x, corners[i], corners[i], corners[i], 0, 0, 0));
  return add_up(distance_upper(x, g), r);
}

std::uint32_t FaceBounder::best_point(const Vec3* corners, std::uint32_t r0, std::uint32_t r1) const {
  std::uint32_t best = r0;
  double least = INFINITY;
  const double near = half_longest_edge(corners);
  for (std::uint32_t r = r0; r < r1; ++r) {
    const Point& x = points_[refs_[r].point];
    if (x.e + near >= least) continue;
    const double v = x.e + std::sqrt(farthest2(corners, x.p));
    if (v < least) least = v, best = r;
  }
  return best;
}

namespace {

// Barycentric weights (of p0, of p1) of x's projection on the triangle's plane; any
// approximation does (they only say which part a point falls in: docs/algorithms.md).
void barycentric(const Vec3* p, const Vec3& x, double& w0, double& w1) {
  const Vec3 ab = p[1] - p[0], ac = p[2] - p[0], ax = x - p[0];
  const double d00 = dot(ab, ab), d01 = dot(ab, ac), d11 = dot(ac, ac), d20 = dot(ax, ab), d21 = dot(ax, ac);
  const double det = d00 * d11 - d01 * d01;
  const double v = det > 0 ? (d11 * d20 - d01 * d21) / det : 1.0 / 3;
  const double w = det > 0 ? (d00 * d21 - d01 * d20) / det : 1.0 / 3;
  w0 = 1 - v - w;
  w1 = v;
}

// The part of a split (Node order: at p0, at p1, at p2, the middle one) of a point with
// weights (a, b, 1 - a - b), and its weights in that part.
int part_of(double& a, double& b) {
  const double c = 1 - a - b;
  if (a >= 0.5) {
    a = 2 * a - 1;
    b = 2 * b;
    return 0;
  }
  if (b >= 0.5) {
    a = 2 * a;
    b = 2 * b - 1;
    return 1;
  }
  if (c >= 0.5) {
    a = 2 * a;
    b = 2 * b;
    return 2;
  }
  const double a2 = 1 - 2 * c, b2 = 1 - 2 * a;  // the middle part is upside down
  a = a2;
  b = b2;
  return 3;
}

}  // namespace

void FaceBounder::point_candidates(const NearestHit* hits, std::size_t n) {
  // Neighbouring samples mostly share their nearest face: the last one is checked first,
  // then a hash table of the face's distinct faces (stamped, so that it is not cleared
  // from face to face). Candidates are in the order of their first point.
  cands_.clear();
  point_cand_.resize(n);
  int bits = 6;
  while ((std::size_t(1) << bits) < 2 * n) ++bits;
  if (slots_.size() < (std::size_t(1) << bits)) {
    slots_.assign(std::size_t(1) << bits, Slot{});
    stamp_ = 0;
  }
  const int shift = 64 - bits;
  if (++stamp_ == 0) {
    std::fill(slots_.begin(), slots_.end(), Slot{});
    stamp_ = 1;
  }
  std::uint32_t last_face = 0, last = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint32_t f = hits[i].face;
    if (i > 0 && f == last_face) {
      point_cand_[i] = last;
      continue;
    }
    std::size_t k = static_cast<std::size_t>((f * 0x9E3779B97F4A7C15ull) >> shift);
    while (slots_[k].stamp == stamp_ && slots_[k].face != f) k = (k + 1) & ((std::size_t(1) << bits) - 1);
    if (slots_[k].stamp != stamp_) {
      slots_[k] = Slot{stamp_, f, static_cast<std::uint32_t>(cands_.size())};
      cands_.push_back({f, certify(index_.triangle(hits[i], scratch_)), hits[i]});
    }
    last_face = f;
    last = point_cand_[i] = slots_[k].cand;
  }
}

void FaceBounder::bound_level(const Vec3& normal, Subdivision& sd, BoundStats& stats, std::uint64_t& tested) {
  batch_.clear();
  for (const Node& nd : level_)
    if (nd.r0 == nd.r1) batch_.add((nd.p[0] + nd.p[1] + nd.p[2]) / 3.0, normal, cands_[nd.best].hit);
  batch_.locate(index_, p_.sign, p_.tile, scratch_, tested);
  std::size_t next_centroid = 0;
  split_.clear();
  for (std::size_t k = 0; k < level_.size(); ++k) {
    Node& nd = level_[k];
    pick_.assign(1, nd.best);
    // A part's corners are computed midpoints: each level may move them by `slack`.
    const double slack = nd.depth * p_.slack * (1 + 1e-15);
    double u;
    if (nd.r0 == nd.r1) {
      const double e = batch_.error[next_centroid];
      stats.add_point(e);
      sd.lower = std::max(sd.lower, std::fabs(e));
      pick_.push_back(candidate(batch_.hits[next_centroid]));
      const Vec3& x = batch_.points[next_centroid++].p;
      nd.located = static_cast<std::uint32_t>(points_.size());
      nd.located_cand = pick_.back();
      points_.push_back({x, std::fabs(e)});
      u = add_up(point_bound(nd.p, x, cands_[pick_.back()].tri), slack);
    } else {
      const Ref& x = refs_[best_point(nd.p, nd.r0, nd.r1)];
      u = add_up(point_bound(nd.p, points_[x.point].p, cands_[x.cand].tri), slack);
    }
    std::uint32_t b = nd.best;
    if (!enough(u, sd.lower)) {
      for (std::uint32_t r = nd.r0; r < nd.r1 && pick_.size() < kNodeCandidates; ++r) {
        const std::uint32_t c = refs_[r].cand;
        if (c != pick_.back() && std::find(pick_.begin(), pick_.end(), c) == pick_.end()) pick_.push_back(c);
      }
      u = std::min(u, add_up(corners_bound(nd.p, pick_.data(), pick_.size(), b), slack));
    }
    ++sd.nodes;
    if (u <= target(sd.lower) || sd.nodes + 4 * split_.size() >= sd.cap) {
      sd.capped |= u > target(sd.lower);
      sd.upper = std::max(sd.upper, u);
      continue;
    }
    nd.best = b;
    split_.push_back(k);
  }
}

void FaceBounder::split_level() {
  next_.clear();
  next_refs_.clear();
  for (std::size_t k : split_) {
    const Node& nd = level_[k];
    const Vec3 m[3] = {(nd.p[0] + nd.p[1]) * 0.5, (nd.p[1] + nd.p[2]) * 0.5, (nd.p[2] + nd.p[0]) * 0.5};
    // (p0, m01, m20), (m01, p1, m12), (m20, m12, p2), (m01, m12, m20)
    const Vec3 parts[4][3] = {{nd.p[0], m[0], m[2]}, {m[0], nd.p[1], m[1]}, {m[2], m[1], nd.p[2]}, {m[0], m[1], m[2]}};
    if (nd.located != kNoPoint) {
      // The centroid of the middle part is the part's own (weights 1/3 in both): no other
      // point falls in a part without points, and that one need not be located again.
      const std::uint32_t at = static_cast<std::uint32_t>(next_refs_.size());
      next_refs_.push_back(Ref{nd.located_cand, nd.located, 1.0 / 3, 1.0 / 3});
      for (int q = 0; q < 4; ++q)
        next_.push_back(Node{{parts[q][0], parts[q][1], parts[q][2]}, nd.best, nd.depth + 1, q == 3 ? at : at + 1, at + 1});
      continue;
    }
    // The node's points into its parts, in one pass: counted, then placed.
    std::uint32_t count[4] = {0, 0, 0, 0};
    part_.resize(nd.r1 - nd.r0);
    for (std::uint32_t r = nd.r0; r < nd.r1; ++r) {
      Ref& x = refs_[r];
      const int q = part_of(x.a, x.b);
      part_[r - nd.r0] = static_cast<std::uint8_t>(q);
      ++count[q];
    }
    std::uint32_t at[4];
    at[0] = static_cast<std::uint32_t>(next_refs_.size());
    for (int q = 1; q < 4; ++q) at[q] = at[q - 1] + count[q - 1];
    next_refs_.resize(at[3] + count[3]);
    for (int q = 0; q < 4; ++q)
      next_.push_back(Node{{parts[q][0], parts[q][1], parts[q][2]}, nd.best, nd.depth + 1, at[q], at[q] + count[q]});
    for (std::uint32_t r = nd.r0; r < nd.r1; ++r) next_refs_[at[part_[r - nd.r0]]++] = refs_[r];
  }
  level_.swap(next_);
  refs_.swap(next_refs_);
}

FaceBound FaceBounder::bound(const StoredTriangle& t, const Vec3& normal, const Sample* samples, const double* err,
                             const NearestHit* hits, std::size_t n, BoundStats& stats, std::uint64_t& tested) {
  Subdivision sd;
  sd.cap = std::min<std::uint64_t>(p_.node_cap, p_.nodes_per_point * (n + 1));
  for (std::size_t i = 0; i < n; ++i) sd.lower = std::max(sd.lower, std::fabs(err[i]));
  const Vec3 corners[3] = {t.v[0], t.v[1], t.v[2]};
  // The stored corners are exact: no slack. The points' bound first (one certified
  // distance, to the best point's own nearest face); the candidates' (three certified
  // distances a candidate) only when it does not settle the face.
  const double near = half_longest_edge(corners);
  std::size_t bp = 0;
  double least = INFINITY;
  for (std::size_t i = 0; i < n; ++i) {
    const double e = std::fabs(err[i]);
    if (e + near >= least) continue;
    const double v = e + std::sqrt(farthest2(corners, samples[i].p));
    if (v < least) least = v, bp = i;
  }
  double u0 = point_bound(corners, samples[bp].p, certify(index_.triangle(hits[bp], scratch_)));
  if (enough(u0, sd.lower)) return {sd.lower, u0};
  point_candidates(hits, n);
  pick_.resize(cands_.size());
  for (std::size_t k = 0; k < cands_.size(); ++k) pick_[k] = static_cast<std::uint32_t>(k);
  std::uint32_t best = 0;
  u0 = std::min(u0, corners_bound(corners, pick_.data(), pick_.size(), best));
  if (u0 <= target(sd.lower)) return {sd.lower, u0};
  refs_.clear();
  points_.clear();
  for (std::size_t i = 0; i < n; ++i) {
    Ref r;
    r.cand = point_cand_[i];
    r.point = static_cast<std::uint32_t>(i);
    barycentric(corners, samples[i].p, r.a, r.b);
    refs_.push_back(r);
    points_.push_back({samples[i].p, std::fabs(err[i])});
  }

  // Subdivision, a level at a time. A part's candidates are its parent's best face and
  // the nearest faces of the points evaluated inside it: the face's samples, or for a part
  // without any, its centroid (located, with the other such parts' of its level, in one
  // batch; an evaluated point, which raises the lower bound).
  ++stats.refined;
  // (The face itself is not settled by the bounds above: split at once.)
  level_.assign(1, Node{{corners[0], corners[1], corners[2]}, best, 0, 0, static_cast<std::uint32_t>(refs_.size())});
  split_.assign(1, 0);
  split_level();
  while (!level_.empty()) {
    bound_level(normal, sd, stats, tested);
    if (split_.empty()) break;
    split_level();
  }
  if (sd.capped) ++stats.unfinished;
  // Both are certified; the parts' is the finer one but for roundings.
  return {sd.lower, std::min(u0, sd.upper)};
}

}  // namespace metro
