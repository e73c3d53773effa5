#pragma once
// A small double-precision 3-vector. Model units throughout.

#include <array>
#include <cmath>
#include <cstdint>

namespace metro {

struct Vec3 {
  double x = 0, y = 0, z = 0;

  constexpr Vec3() = default;
  constexpr Vec3(double x_, double y_, double z_) : x(x_), y(y_), z(z_) {}

  constexpr double operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
  double& operator[](int i) { return i == 0 ? x : (i == 1 ? y : z); }

  constexpr Vec3 operator+(const Vec3& o) const { return {x + o.x, y + o.y, z + o.z}; }
  constexpr Vec3 operator-(const Vec3& o) const { return {x - o.x, y - o.y, z - o.z}; }
  constexpr Vec3 operator-() const { return {-x, -y, -z}; }
  constexpr Vec3 operator*(double s) const { return {x * s, y * s, z * s}; }
  constexpr Vec3 operator/(double s) const { return {x / s, y / s, z / s}; }
  Vec3& operator+=(const Vec3& o) {
    x += o.x;
    y += o.y;
    z += o.z;
    return *this;
  }
  Vec3& operator-=(const Vec3& o) {
    x -= o.x;
    y -= o.y;
    z -= o.z;
    return *this;
  }
  constexpr bool operator==(const Vec3& o) const { return x == o.x && y == o.y && z == o.z; }
  constexpr bool operator!=(const Vec3& o) const { return !(*this == o); }
};

inline constexpr Vec3 operator*(double s, const Vec3& v) { return v * s; }
inline constexpr double dot(const Vec3& a, const Vec3& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline constexpr Vec3 cross(const Vec3& a, const Vec3& b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline double norm2(const Vec3& a) { return dot(a, a); }
inline double norm(const Vec3& a) { return std::sqrt(dot(a, a)); }
// Plain comparisons (one instruction each), not std::fmin/fmax, which the x86-64 baseline
// calls into libm for; coordinates are finite by the time they get here.
inline constexpr double min(double a, double b) { return b < a ? b : a; }
inline constexpr double max(double a, double b) { return a < b ? b : a; }
inline Vec3 min(const Vec3& a, const Vec3& b) { return {min(a.x, b.x), min(a.y, b.y), min(a.z, b.z)}; }
inline Vec3 max(const Vec3& a, const Vec3& b) { return {max(a.x, b.x), max(a.y, b.y), max(a.z, b.z)}; }
inline bool is_finite(const Vec3& a) { return std::isfinite(a.x) && std::isfinite(a.y) && std::isfinite(a.z); }

// An axis-aligned box; empty() until something is added.
struct Box3 {
  Vec3 lo{INFINITY, INFINITY, INFINITY};
  Vec3 hi{-INFINITY, -INFINITY, -INFINITY};

  bool empty() const { return !(lo.x <= hi.x); }
  void add(const Vec3& p) {
    lo = min(lo, p);
    hi = max(hi, p);
  }
  void add(const Box3& b) {
    lo = min(lo, b.lo);
    hi = max(hi, b.hi);
  }
  Vec3 size() const { return empty() ? Vec3{} : hi - lo; }
  double diagonal() const { return empty() ? 0.0 : norm(hi - lo); }
  Vec3 center() const { return (lo + hi) * 0.5; }
  bool contains(const Vec3& p) const {
    return p.x >= lo.x && p.x <= hi.x && p.y >= lo.y && p.y <= hi.y && p.z >= lo.z && p.z <= hi.z;
  }
  bool intersects(const Box3& b) const {
    return !(b.lo.x > hi.x || b.hi.x < lo.x || b.lo.y > hi.y || b.hi.y < lo.y || b.lo.z > hi.z ||
             b.hi.z < lo.z);
  }
};

// Squared distance from p to the box (0 inside).
inline double box_distance2(const Box3& b, const Vec3& p) {
  double dx = max(0.0, max(b.lo.x - p.x, p.x - b.hi.x));
  double dy = max(0.0, max(b.lo.y - p.y, p.y - b.hi.y));
  double dz = max(0.0, max(b.lo.z - p.z, p.z - b.hi.z));
  return dx * dx + dy * dy + dz * dz;
}

using Face = std::array<std::uint32_t, 3>;
using Triangle = std::array<Vec3, 3>;

}  // namespace metro
