#pragma once
// certified_distance: an upper bound of the distance from a point to a triangle that holds
// in real arithmetic for the stored double coordinates (SPEC.md, "Bounds"). The certified
// upper bound of the Hausdorff distance (compare/face_bounds.cpp) is built from it.
//
// Any point q of the triangle gives d(p, T) <= |p - q|. We take q in exact real terms as
// q = o + s (e1 - o) + t (e2 - o) with s, t >= 0 and s + t <= 1 holding exactly for the
// doubles s, t (so that q lies in T), where (o, e1, e2) are T's corners and (s, t) come
// from the closest point that point_triangle.h computes (a vertex: s = t = 0; an edge: t =
// 0; the face: its barycentrics, clamped). Then, with u = 2^-53:
//  - q's computed coordinates q~ differ from q's by at most gamma_4 (|o| + |e1 - o| +
//    |e2 - o|) per axis (two differences, two products, two sums; Higham, "Accuracy and
//    Stability of Numerical Algorithms", 3.1), bounded by kPointSlack times an L1 sum
//    that exceeds it (CertifiedTriangle), which exceeds the Euclidean norm of the per-axis
//    errors;
//  - |p - q~| computed as sqrt of a sum of three squares of rounded differences is within
//    a factor (1 + 4u) of the exact value, and a relative kNormSlack covers that and the
//    final products' and sums' roundings, with an absolute kTiny for underflow.
// So d(p, T) <= |p - q| <= |p - q~| + |q~ - q| <= the returned value.

#include <algorithm>
#include <cmath>

#include "metro/index/point_triangle.h"

namespace metro {

namespace certified {
constexpr double kPointSlack = 1e-15;  // >= gamma_4 (4u / (1 - 4u)) with the L1 sum's own rounding
constexpr double kNormSlack = 2e-15;   // >= (1 + 4u)(1 + u)^2 - 1, relative
constexpr double kTiny = 1e-150;       // absolute: squares that underflow

// s + t <= 1 exactly, for doubles s, t in [0, 1].
inline bool sum_at_most_one(double s, double t) {
  const double sum = s + t;
  if (sum < 1) return true;
  if (sum > 1) return false;
  // sum == 1: the rounding error of the sum (TwoSum) decides.
  const double bb = sum - s, err = (s - (sum - bb)) + (t - bb);
  return err <= 0;
}

inline double clamp01(double x) { return x > 0 ? (x < 1 ? x : 1.0) : 0.0; }

// |p - q~| + |q~ - q| rounded up, for q = o + s (e1 - o) + t (e2 - o), s, t already valid;
// `point_error` bounds |q~ - q| (CertifiedTriangle::point_error).
inline double upper_through(const Vec3& p, const Vec3& o, const Vec3& e1, const Vec3& e2, double s, double t,
                            double point_error) {
  const Vec3 q = o + (e1 - o) * s + (e2 - o) * t;
  const Vec3 d = p - q;
  const double len = std::sqrt(dot(d, d));
  return (len * (1 + kNormSlack) + point_error) * (1 + kNormSlack) + kTiny;
}

// The same through the closest point of segment [o, e] (a parameter clamped to [0, 1]).
inline double upper_on_segment(const Vec3& p, const Vec3& o, const Vec3& e, double s, double point_error) {
  return upper_through(p, o, e, e, clamp01(s), 0.0, point_error);
}
}  // namespace certified

// A reference triangle ready for certified bounds: the prepared triangle, and a bound of
// the rounding error of any point o + s (e1 - o) + t (e2 - o) computed on it:
// kPointSlack x sum over the axes of (the largest |corner coordinate| + 2 x the extent),
// which is at least the L1 sum |o| + |e1 - o| + |e2 - o| for any corner o (the 1.01
// covers the sum's own rounding).
struct CertifiedTriangle {
  PreparedTriangle t;
  double point_error = 0;
};

inline CertifiedTriangle certify(const PreparedTriangle& t) {
  CertifiedTriangle c;
  c.t = t;
  double l1 = 0;
  for (int k = 0; k < 3; ++k) {
    const double lo = std::min({t.a[k], t.b[k], t.c[k]}), hi = std::max({t.a[k], t.b[k], t.c[k]});
    l1 += std::max(std::fabs(lo), std::fabs(hi)) + 2 * (hi - lo);
  }
  c.point_error = certified::kPointSlack * l1 * 1.01;
  return c;
}

// An upper bound of d(p, T), T = (a, b, c) as stored, true in real arithmetic; within a few
// ulps of the computed distance (plus ~1e-15 of the coordinates' magnitude). The point q
// is the one closest_point finds: the projection if it is inside (its barycentrics, the
// sum checked exactly), else the nearest point of the edges the projection lies beyond
// (the best of them); slivers take the general test.
inline double distance_upper(const Vec3& p, const CertifiedTriangle& ct) {
  using namespace certified;
  const PreparedTriangle& g = ct.t;
  const double err = ct.point_error;
  if (g.inv_det > 0) {
    const Vec3 ab = g.b - g.a, ac = g.c - g.a, ap = p - g.a;
    const double d20 = dot(ap, ab), d21 = dot(ap, ac);
    const double v = (g.d11 * d20 - g.d01 * d21) * g.inv_det;
    const double w = (g.d00 * d21 - g.d01 * d20) * g.inv_det;
    if (v >= 0 && w >= 0 && sum_at_most_one(v, w)) return upper_through(p, g.a, g.b, g.c, v, w, err);
    double best = INFINITY;
    if (w < 0) best = std::min(best, upper_on_segment(p, g.a, g.b, d20 * g.inv_ab, err));
    if (v < 0) best = std::min(best, upper_on_segment(p, g.a, g.c, d21 * g.inv_ac, err));
    if (v + w > 1 || (v >= 0 && w >= 0))  // (both >= 0 here: their sum exceeds 1 exactly)
      best = std::min(best, upper_on_segment(p, g.b, g.c, (d21 - d20 - g.d01 + g.d00) * g.inv_bc, err));
    return best;
  }
  const ClosestPoint cp = closest_point_on_triangle(p, g.a, g.b, g.c);
  const Vec3 &a = g.a, &b = g.b, &c = g.c;
  auto edge = [&](const Vec3& o, const Vec3& e) {
    const Vec3 oe = e - o;
    const double len2 = dot(oe, oe);
    return upper_on_segment(p, o, e, len2 > 0 ? dot(p - o, oe) / len2 : 0.0, err);
  };
  switch (cp.feature) {
    case Feature::vertex0: return upper_through(p, a, a, a, 0, 0, 0);
    case Feature::vertex1: return upper_through(p, b, b, b, 0, 0, 0);
    case Feature::vertex2: return upper_through(p, c, c, c, 0, 0, 0);
    case Feature::edge01: return edge(a, b);
    case Feature::edge12: return edge(b, c);
    case Feature::edge20: return edge(a, c);
    case Feature::face: break;
  }
  // The face of a sliver: the projection's barycentrics, clamped into the triangle exactly.
  const Vec3 ab = b - a, ac = c - a, ap = p - a;
  const double d00 = dot(ab, ab), d01 = dot(ab, ac), d11 = dot(ac, ac), d20 = dot(ap, ab), d21 = dot(ap, ac);
  const double det = d00 * d11 - d01 * d01;
  double s = 0, t = 0;
  if (det > 0) {
    s = clamp01((d11 * d20 - d01 * d21) / det);
    t = clamp01((d00 * d21 - d01 * d20) / det);
  }
  if (s + t > 1) {  // onto the edge s + t = 1, then exactly below it
    const double sum = s + t;
    s /= sum;
    t /= sum;
  }
  while (!sum_at_most_one(s, t)) {
    // Shrink the larger toward 0 until the sum is at most 1 (a step of an ulp or two).
    if (s >= t) s = std::nextafter(s, 0.0);
    else t = std::nextafter(t, 0.0);
  }
  return upper_through(p, a, b, c, s, t, err);
}

}  // namespace metro
