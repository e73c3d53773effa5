#pragma once
// point_triangle: the exact closest point of a triangle to a point, in double precision.
//
// Ericson's region test ("Real-Time Collision Detection", 2005, 5.1.5): the point is
// classified against the Voronoi regions of the triangle's vertices, edges and face using
// dot products only. Zero-area and near-degenerate triangles (where the face branch would
// divide by a vanishing |ab x ac|^2) fall back to the nearest of the three edges, which is
// exact for any triangle, segments of zero length included.
//
// Both of metro's indices (the OpenVDB grid and the Embree oracle) call this same function
// on the same double coordinates, so they agree to the last bit whenever they find the
// same face.

#include <cmath>
#include <cstdint>

#include "metro/core/vec.h"

namespace metro {

// Where the closest point lies: the face interior, a vertex, or an edge (k -> k+1).
enum class Feature : std::uint8_t { face = 0, vertex0, vertex1, vertex2, edge01, edge12, edge20 };

struct ClosestPoint {
  Vec3 point;
  double distance2;  // |p - point|^2
  Feature feature;
};

namespace detail {
inline ClosestPoint closest_on_segment(const Vec3& p, const Vec3& a, const Vec3& b, Feature fa, Feature fb,
                                       Feature fe) {
  Vec3 ab = b - a;
  double len2 = dot(ab, ab);
  double t = len2 > 0 ? dot(p - a, ab) / len2 : 0.0;
  ClosestPoint r;
  if (!(t > 0)) {
    r.point = a;
    r.feature = fa;
  } else if (t >= 1) {
    r.point = b;
    r.feature = fb;
  } else {
    r.point = a + ab * t;
    r.feature = fe;
  }
  Vec3 d = p - r.point;
  r.distance2 = dot(d, d);
  return r;
}
}  // namespace detail

// The closest point of triangle (a, b, c) to p. Any triangle, degenerate ones included.
inline ClosestPoint closest_point_on_triangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 ab = b - a, ac = c - a, ap = p - a;
  const double d1 = dot(ab, ap), d2 = dot(ac, ap);
  ClosestPoint r;
  auto done = [&](const Vec3& q, Feature f) {
    r.point = q;
    r.feature = f;
    Vec3 d = p - q;
    r.distance2 = dot(d, d);
    return r;
  };
  if (d1 <= 0 && d2 <= 0) return done(a, Feature::vertex0);
  const Vec3 bp = p - b;
  const double d3 = dot(ab, bp), d4 = dot(ac, bp);
  if (d3 >= 0 && d4 <= d3) return done(b, Feature::vertex1);
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const double v = d1 / (d1 - d3);
    return done(a + ab * v, Feature::edge01);
  }
  const Vec3 cp = p - c;
  const double d5 = dot(ab, cp), d6 = dot(ac, cp);
  if (d6 >= 0 && d5 <= d6) return done(c, Feature::vertex2);
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const double w = d2 / (d2 - d6);
    return done(a + ac * w, Feature::edge20);
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return done(b + (c - b) * w, Feature::edge12);
  }
  // Inside the face's prism. va + vb + vc = |ab x ac|^2 in exact arithmetic. A sliver or
  // zero-area triangle makes it vanish (or go negative by rounding): then the candidates
  // are the face point, if it is a valid one, and the nearest points of the three edges.
  const double denom = va + vb + vc;
  const double scale = dot(ab, ab) * dot(ac, ac);
  double v = 0, w = 0;
  if (denom > 0) {
    const double inv = 1.0 / denom;
    v = vb * inv;
    w = vc * inv;
    if (denom > 1e-12 * scale) return done(a + ab * v + ac * w, Feature::face);
  }
  ClosestPoint best = detail::closest_on_segment(p, a, b, Feature::vertex0, Feature::vertex1, Feature::edge01);
  ClosestPoint e1 = detail::closest_on_segment(p, b, c, Feature::vertex1, Feature::vertex2, Feature::edge12);
  ClosestPoint e2 = detail::closest_on_segment(p, c, a, Feature::vertex2, Feature::vertex0, Feature::edge20);
  if (e1.distance2 < best.distance2) best = e1;
  if (e2.distance2 < best.distance2) best = e2;
  if (denom > 0 && v >= 0 && w >= 0 && v + w <= 1) {
    ClosestPoint f = done(a + ab * v + ac * w, Feature::face);
    if (f.distance2 < best.distance2) best = f;
  }
  return best;
}

// A triangle with what the common case needs precomputed: the Gram matrix of its edges
// ab, ac, the inverse of its determinant |ab x ac|^2 and of its squared edge lengths.
struct PreparedTriangle {
  Vec3 a, b, c;
  float lo[3], hi[3];  // bounding box, rounded outwards to float
  double d00 = 0, d01 = 0, d11 = 0;
  double inv_det = 0;  // 0: a sliver or degenerate triangle, always the general path
  double inv_ab = 0, inv_ac = 0, inv_bc = 0;  // 1 / |edge|^2, set when inv_det > 0
};

inline PreparedTriangle prepare_triangle(const Vec3& a, const Vec3& b, const Vec3& c) {
  PreparedTriangle t;
  t.a = a;
  t.b = b;
  t.c = c;
  const Vec3 lo = min(min(a, b), c), hi = max(max(a, b), c);
  for (int k = 0; k < 3; ++k) {
    float l = static_cast<float>(lo[k]), h = static_cast<float>(hi[k]);
    t.lo[k] = static_cast<double>(l) > lo[k] ? std::nextafter(l, -INFINITY) : l;
    t.hi[k] = static_cast<double>(h) < hi[k] ? std::nextafter(h, INFINITY) : h;
  }
  const Vec3 ab = b - a, ac = c - a;
  t.d00 = dot(ab, ab);
  t.d01 = dot(ab, ac);
  t.d11 = dot(ac, ac);
  const double det = t.d00 * t.d11 - t.d01 * t.d01;
  // Slivers (|sin angle| < 1e-6) take the general path, which handles them exactly.
  t.inv_det = det > 1e-12 * t.d00 * t.d11 ? 1.0 / det : 0.0;
  if (t.inv_det > 0) {
    t.inv_ab = 1.0 / t.d00;
    t.inv_ac = 1.0 / t.d11;
    t.inv_bc = 1.0 / norm2(c - b);
  }
  return t;
}

namespace detail {
// The closest point of segment [o, e] (o + t (e - o), t already computed) to p, if nearer
// than `best`.
inline void segment_candidate(const Vec3& p, const Vec3& o, const Vec3& e, const Vec3& oe, double t, Feature fo,
                              Feature fe, Feature fedge, ClosestPoint& best) {
  Vec3 q;
  Feature f;
  if (!(t > 0)) {
    q = o;
    f = fo;
  } else if (t >= 1) {
    q = e;
    f = fe;
  } else {
    q = o + oe * t;
    f = fedge;
  }
  const Vec3 d = p - q;
  const double d2 = dot(d, d);
  if (d2 < best.distance2) {
    best.point = q;
    best.distance2 = d2;
    best.feature = f;
  }
}
}  // namespace detail

// The same closest point from the precomputed terms: the barycentrics (1 - v - w, v, w)
// of p's projection onto the plane. Inside, the projection is the answer. Outside, the
// answer is the closest point of the projection (Pythagoras), which lies on an edge whose
// line separates the projection from the triangle, i.e. an edge whose opposite
// barycentric is negative: one or two segments, their parameters from the dot products
// already made. Slivers and degenerate triangles take Ericson's general test above.
inline ClosestPoint closest_point(const Vec3& p, const PreparedTriangle& t) {
  if (!(t.inv_det > 0)) return closest_point_on_triangle(p, t.a, t.b, t.c);
  const Vec3 ab = t.b - t.a, ac = t.c - t.a, ap = p - t.a;
  const double d20 = dot(ap, ab), d21 = dot(ap, ac);
  const double v = (t.d11 * d20 - t.d01 * d21) * t.inv_det;
  const double w = (t.d00 * d21 - t.d01 * d20) * t.inv_det;
  ClosestPoint r;
  if (v >= 0 && w >= 0 && v + w <= 1) {
    r.point = t.a + ab * v + ac * w;
    r.feature = Feature::face;
    const Vec3 d = p - r.point;
    r.distance2 = dot(d, d);
    return r;
  }
  r.distance2 = INFINITY;
  if (w < 0) detail::segment_candidate(p, t.a, t.b, ab, d20 * t.inv_ab, Feature::vertex0, Feature::vertex1, Feature::edge01, r);
  if (v < 0) detail::segment_candidate(p, t.a, t.c, ac, d21 * t.inv_ac, Feature::vertex0, Feature::vertex2, Feature::edge20, r);
  if (v + w > 1) {
    // (p - b) . (c - b) = (ap - ab) . (ac - ab)
    const double tb = (d21 - d20 - t.d01 + t.d00) * t.inv_bc;
    detail::segment_candidate(p, t.b, t.c, t.c - t.b, tb, Feature::vertex1, Feature::vertex2, Feature::edge12, r);
  }
  return r;
}

// A lower bound of |p - t|^2: the squared distance to its bounding box.
inline double box_lower_bound2(const Vec3& p, const PreparedTriangle& t) {
  const double dx = max(0.0, max(t.lo[0] - p.x, p.x - t.hi[0]));
  const double dy = max(0.0, max(t.lo[1] - p.y, p.y - t.hi[1]));
  const double dz = max(0.0, max(t.lo[2] - p.z, p.z - t.hi[2]));
  return dx * dx + dy * dy + dz * dz;
}

// Squared distance only.
inline double point_triangle_distance2(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  return closest_point_on_triangle(p, a, b, c).distance2;
}

}  // namespace metro
