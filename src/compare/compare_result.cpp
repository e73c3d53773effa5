// The comparison's results: what a side and a whole comparison give, and the paper's
// warning on the meshes' diagonals.

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "metro/compare/compare.h"
#include "metro/core/json.h"
#include "metro/core/paths.h"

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

namespace {

// v rounded down to 3 significant digits, as text: a step no larger than v.
std::string down3(double v) {
  if (!(v > 0)) return "0";
  const double unit = std::pow(10.0, std::floor(std::log10(v)) - 2);
  char b[32];
  std::snprintf(b, sizeof b, "%.3g", std::floor(v / unit) * unit);
  return b;
}

}  // namespace

std::vector<std::string> small_face_warnings(const CompareResult& r) {
  std::vector<std::string> out;
  auto side = [&](const char* name, const SideResult& s, const MeshStats& pivot) {
    if (!s.small_faces || !(pivot.area > 0)) return;
    const SmallFaces& f = *s.small_faces;
    const double share = f.area / pivot.area;
    if (!(share > 0.01)) return;
    char h[32], n[32];
    std::snprintf(h, sizeof h, "%.4g", s.h);
    std::string w = std::string(name) + ": " + format_double(std::round(share * 1000) / 10) + "% of " +
                    base_name(pivot.file) + "'s area is in faces smaller than the step squared (h = " + h +
                    "): each gets one sample at most, drawn at random, so the maximum may miss them";
    if (f.min_area > 0 && pivot.bbox_diagonal > 0) {
      std::snprintf(n, sizeof n, "%.2g", pivot.area / f.min_area);
      w += "; -l " + down3(100 * std::sqrt(f.min_area) / pivot.bbox_diagonal) + " (about " + n +
           " samples) gives every face a sample";
    }
    out.push_back(w);
  };
  side("forward", r.forward, r.a);
  if (r.backward) side("backward", *r.backward, r.b);
  return out;
}

std::vector<std::string> compare_warnings(const CompareResult& r) {
  std::vector<std::string> w = diagonal_warnings(r.a, r.b);
  for (auto& s : small_face_warnings(r)) w.push_back(std::move(s));
  auto bound = [&](const char* name, const SideResult& s) {
    if (!s.bounds || s.bounds->unfinished == 0) return;
    w.push_back(std::string(name) + ": " + std::to_string(s.bounds->unfinished) +
                " faces reached the subdivision limit of the certified bound: \"upper\" holds, but may exceed "
                "\"max\" by more than --bound-tolerance");
  };
  bound("forward", r.forward);
  if (r.backward) bound("backward", *r.backward);
  // Far fewer samples than the area and the step promise: faces narrower than the step
  // (slivers) hold fewer lattice points than their area would.
  auto few = [&](const char* name, const SideResult& s, const MeshStats& pivot) {
    if (!(s.h > 0)) return;
    const double expected = pivot.area / (s.h * s.h);
    if (!(static_cast<double>(s.stats.samples) * 10 < expected)) return;
    char msg[320];
    std::snprintf(msg, sizeof msg,
                  ": %llu samples where the step h = %.4g promises about %.3g: faces narrower than the step hold "
                  "fewer lattice points than their area; -r (Monte Carlo) samples them by area",
                  static_cast<unsigned long long>(s.stats.samples), s.h, expected);
    w.push_back(std::string(name) + ": " + base_name(pivot.file) + msg);
  };
  few("forward", r.forward, r.a);
  if (r.backward) few("backward", *r.backward, r.b);
  return w;
}

void set_hausdorff(CompareResult& r) {
  r.hausdorff.reset();
  r.hausdorff_upper.reset();
  if (!r.backward) return;
  r.hausdorff = std::max(r.forward.stats.max, r.backward->stats.max);
  if (r.forward.stats.upper && r.backward->stats.upper)
    r.hausdorff_upper = std::max(*r.forward.stats.upper, *r.backward->stats.upper);
}

}  // namespace metro
