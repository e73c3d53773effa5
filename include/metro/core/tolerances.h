#pragma once
// The tolerances of the exact queries, each named once with the reason for its value.
// None of them changes an answer: each widens a bound or a range so that a face as near as
// the best, or nearer by a rounding, is never left out (docs/algorithms.md, "Exactness").

#include <algorithm>
#include <cmath>
#include <limits>

#include "metro/core/vec.h"

namespace metro {

// The relative rounding error of a distance, a plane bound or a closest point computed
// from coordinates of magnitude up to M: each is a few tens of roundings of M (a
// point-triangle distance takes about 30 operations, each rounding at most M eps / 2), so
// 64 eps M covers it with room to spare.
constexpr double kRoundingEps = 64 * std::numeric_limits<double>::epsilon();

// kRoundingEps at the scale of a point p and of the mesh's largest coordinate magnitude.
inline double rounding_tolerance(const Vec3& p, double scale) {
  return kRoundingEps * (std::max({std::fabs(p.x), std::fabs(p.y), std::fabs(p.z)}) + scale);
}

// A range radius (or squared radius) widened by this factor covers the rounding of the
// distances that define it, which are relative errors far below 1e-9.
constexpr double kRangeSlack = 1 + 1e-9;
// ... plus this much, so that a range of radius 0 (a point on the surface) is not empty.
// Its square, kRangeFloor2, is the floor of a squared radius.
constexpr double kRangeFloor = 1e-150;
constexpr double kRangeFloor2 = 1e-300;

// Cells are closed boxes made larger by this fraction of a cell on every side, so that a
// face on a cell's border (up to rounding) is in both cells.
constexpr double kCellSlack = 1e-9;

// A sample group settles its samples from shared candidates only while it is within this
// many tiles of the other mesh: farther, the candidates' shell holds too many faces and
// one query per sample is cheaper (docs/algorithms.md, "Groups").
constexpr double kGroupReachTiles = 4;

// The sign of a signed error: a dot product within 1e-12 of the product of the vectors'
// lengths is rounding noise of an exact zero (compared squared: 1e-24).
constexpr double kSignZero2 = 1e-24;

}  // namespace metro
