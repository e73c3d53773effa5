#pragma once
// The mesh's bounding sphere for its diameter (ingest.cpp). Private to the ingest stage.

#include <cmath>
#include <cstdint>

#include "metro/core/vec.h"

namespace metro::detail {

// EPOS-13 + Ritter: an approximate minimal bounding sphere (Larsson, "Fast and tight
// fitting bounding spheres", 2008). Deterministic: the extremes are the same in any order
// (of equal projections, the lowest vertex's), and the growth takes points in vertex order.
class SphereFit {
public:
  void extremes(const Vec3& p, std::uint64_t id) {
    for (int k = 0; k < 13; ++k) {
      double d = dot(p, kDir[k]);
      if (!have_ || d < lo_[k] || (d == lo_[k] && id < loi_[k])) {
        lo_[k] = d;
        lop_[k] = p;
        loi_[k] = id;
      }
      if (!have_ || d > hi_[k] || (d == hi_[k] && id < hii_[k])) {
        hi_[k] = d;
        hip_[k] = p;
        hii_[k] = id;
      }
    }
    have_ = true;
  }
  void start() {
    if (!have_) return;
    double best = -1;
    for (int k = 0; k < 13; ++k) {
      double d = norm2(hip_[k] - lop_[k]);
      if (d > best) {
        best = d;
        c_ = (hip_[k] + lop_[k]) * 0.5;
        r_ = 0.5 * std::sqrt(d);
      }
    }
  }
  void grow(const Vec3& p) {
    double d = norm(p - c_);
    if (d <= r_) return;
    double nr = 0.5 * (r_ + d);
    c_ = c_ + (p - c_) * ((nr - r_) / d);
    r_ = nr;
  }
  double diameter() const { return have_ ? 2 * r_ : 0.0; }

private:
  static constexpr Vec3 kDir[13] = {{1, 0, 0},  {0, 1, 0},  {0, 0, 1},  {1, 1, 1},  {1, 1, -1},
                                    {1, -1, 1}, {1, -1, -1}, {1, 1, 0},  {1, -1, 0}, {1, 0, 1},
                                    {1, 0, -1}, {0, 1, 1},  {0, 1, -1}};
  bool have_ = false;
  double lo_[13] = {}, hi_[13] = {};
  std::uint64_t loi_[13] = {}, hii_[13] = {};
  Vec3 lop_[13], hip_[13];
  Vec3 c_;
  double r_ = 0;
};

}  // namespace metro::detail
