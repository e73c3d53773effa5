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
  cands_.push_back({hit.face, certify(index_.triangle(hit, scratch_))});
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
  // Neighbouring samples mostly share their nearest face: a short list searched from its
  // last entry, and a sort by face id when there are many.
  cands_.clear();
  point_cand_.resize(n);
  pick_.clear();  // (the distinct face ids, while they are few)
  bool many = false;
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint32_t f = hits[i].face;
    std::size_t k = pick_.size();
    if (k && pick_[k - 1] == f) {
      point_cand_[i] = static_cast<std::uint32_t>(k - 1);
      continue;
    }
    k = static_cast<std::size_t>(std::find(pick_.begin(), pick_.end(), f) - pick_.begin());
    if (k == pick_.size()) {
      if (pick_.size() == kNodeCandidates) {
        many = true;
        break;
      }
      pick_.push_back(f);
      cands_.push_back({f, certify(index_.triangle(hits[i], scratch_))});
    }
    point_cand_[i] = static_cast<std::uint32_t>(k);
  }
  if (!many) return;
  cands_.clear();
  by_face_.clear();
  for (std::size_t i = 0; i < n; ++i) by_face_.push_back({hits[i].face, static_cast<std::uint32_t>(i)});
  std::sort(by_face_.begin(), by_face_.end());
  for (std::size_t k = 0; k < n; ++k) {
    if (k == 0 || by_face_[k].first != by_face_[k - 1].first)
      cands_.push_back({by_face_[k].first, certify(index_.triangle(hits[by_face_[k].second], scratch_))});
    point_cand_[by_face_[k].second] = static_cast<std::uint32_t>(cands_.size() - 1);
  }
}

void FaceBounder::bound_level(const Vec3& normal, Subdivision& sd, BoundStats& stats, std::uint64_t& tested) {
  batch_.clear();
  for (const Node& nd : level_)
    if (nd.r0 == nd.r1) batch_.add((nd.p[0] + nd.p[1] + nd.p[2]) / 3.0, normal);
  batch_.locate(index_, p_.sign, p_.tile, scratch_, tested);
  std::size_t next_centroid = 0;
  split_.clear();
  for (std::size_t k = 0; k < level_.size(); ++k) {
    Node& nd = level_[k];
    pick_.assign(1, nd.best);
    if (nd.r0 == nd.r1) {
      const double e = batch_.error[next_centroid];
      stats.add_point(e);
      sd.lower = std::max(sd.lower, std::fabs(e));
      pick_.push_back(candidate(batch_.hits[next_centroid++]));
    }
    for (std::uint32_t r = nd.r0; r < nd.r1 && pick_.size() < kNodeCandidates; ++r) {
      const std::uint32_t c = refs_[r].cand;
      if (c != pick_.back() && std::find(pick_.begin(), pick_.end(), c) == pick_.end()) pick_.push_back(c);
    }
    std::uint32_t b = 0;
    // A part's corners are computed midpoints: each level may move them by `slack`.
    const double u = corners_bound(nd.p, pick_.data(), pick_.size(), b) + nd.depth * p_.slack;
    ++sd.nodes;
    if (u <= target(sd.lower) || sd.nodes + 4 * split_.size() >= p_.node_cap) {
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
  for (std::size_t i = 0; i < n; ++i) sd.lower = std::max(sd.lower, std::fabs(err[i]));
  const Vec3 corners[3] = {t.v[0], t.v[1], t.v[2]};
  point_candidates(hits, n);
  pick_.resize(cands_.size());
  for (std::size_t k = 0; k < cands_.size(); ++k) pick_[k] = static_cast<std::uint32_t>(k);
  std::uint32_t best = 0;
  const double u0 = corners_bound(corners, pick_.data(), pick_.size(), best);  // stored corners: exact, no slack
  if (u0 <= target(sd.lower)) return {sd.lower, u0};

  // Subdivision, a level at a time. A part's candidates are its parent's best face and
  // the nearest faces of the points evaluated inside it: the face's samples, or for a part
  // without any, its centroid (located, with the other such parts' of its level, in one
  // batch; an evaluated point, which raises the lower bound).
  ++stats.refined;
  refs_.clear();
  for (std::size_t i = 0; i < n; ++i) {
    Ref r;
    r.cand = point_cand_[i];
    barycentric(corners, samples[i].p, r.a, r.b);
    refs_.push_back(r);
  }
  level_.assign(1, Node{{corners[0], corners[1], corners[2]}, best, 0, 0, static_cast<std::uint32_t>(refs_.size())});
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
