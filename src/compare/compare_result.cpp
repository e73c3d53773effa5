// The comparison's results: what a side and a whole comparison give, and the paper's
// warning on the meshes' diagonals.

#include <algorithm>

#include "metro/compare/compare.h"
#include "metro/core/json.h"

namespace metro {

std::vector<std::string> diagonal_warnings(const MeshStats& a, const MeshStats& b) {
  const double da = a.bbox_diagonal, db = b.bbox_diagonal;
  if (std::max(da, db) > 1.1 * std::min(da, db))
    return {"the bounding-box diagonals differ by more than 10% (" + format_double(da) + " and " + format_double(db) +
            "): the meshes may not describe the same surface"};
  return {};
}

std::optional<VerifyResult> CompareResult::verify() const {
  if (!forward.verify) return std::nullopt;
  VerifyResult v = *forward.verify;
  if (backward && backward->verify) {
    v.samples += backward->verify->samples;
    v.max_abs_diff = std::max(v.max_abs_diff, backward->verify->max_abs_diff);
  }
  return v;
}

}  // namespace metro
