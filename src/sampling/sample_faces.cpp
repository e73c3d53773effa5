#include "metro/sampling/sample_faces.h"

#include <algorithm>
#include <cmath>

#include "metro/core/error.h"

namespace metro {

FaceFrame face_frame(const Triangle& t) {
  FaceFrame f;
  double l2[3];
  for (int k = 0; k < 3; ++k) l2[k] = norm2(t[(k + 1) % 3] - t[k]);
  int k = 0;
  if (l2[1] > l2[k]) k = 1;
  if (l2[2] > l2[k]) k = 2;
  f.base = k;
  f.o = t[k];
  f.L = std::sqrt(l2[k]);
  if (!(f.L > 0)) return f;  // all three corners coincide
  f.U = (t[(k + 1) % 3] - t[k]) / f.L;
  const Vec3 w = t[(k + 2) % 3] - t[k];
  // The longest edge's angles are acute, so the third corner projects onto the edge;
  // clamp what rounding may push past its ends.
  f.cu = std::clamp(dot(w, f.U), 0.0, f.L);
  const Vec3 perp = w - f.U * dot(w, f.U);
  f.H = norm(perp);
  f.V = f.H > 0 ? perp / f.H : Vec3{};
  f.valid = true;
  return f;
}

void raster_size(const FaceFrame& f, double h, std::int32_t& width, std::int32_t& height) {
  width = std::max<std::int32_t>(1, static_cast<std::int32_t>(std::ceil(f.L / h)));
  height = std::max<std::int32_t>(1, static_cast<std::int32_t>(std::ceil(f.H / h)));
}

namespace {

Vec3 uniform_point(const Triangle& t, double r1, double r2) {
  const double s = std::sqrt(r1);
  return t[0] * (1 - s) + t[1] * (s * (1 - r2)) + t[2] * (s * r2);
}

}  // namespace

void sample_triangle(const Triangle& t, std::uint32_t face, const SamplingParams& sp, std::vector<Sample>& out) {
  const double h = sp.h, h2 = h * h;
  const double area = triangle_area(t);
  if (sp.montecarlo) {
    const double expected = area / h2;
    if (!(expected > 0)) return;
    if (expected > 1e9) throw InputError("face " + std::to_string(face) + " would take over 10^9 samples: the step is too fine");
    auto k = static_cast<std::uint32_t>(std::floor(expected));
    if (sp.rng.uniform(face, 0) < expected - std::floor(expected)) ++k;
    if (k == 0) return;
    // A face of area >= h^2 shares its area among its k >= 1 samples; a smaller one's single
    // sample (drawn with probability area / h^2) stands for h^2: unbiased either way.
    const double w = expected >= 1 ? area / k : h2;
    for (std::uint32_t s = 0; s < k; ++s)
      out.push_back({uniform_point(t, sp.rng.uniform(face, 1 + 2 * s), sp.rng.uniform(face, 2 + 2 * s)), w, -1, -1});
    return;
  }
  const FaceFrame f = face_frame(t);
  const std::size_t before = out.size();
  if (f.valid && f.H > 0) {
    if (f.L / h * (f.H / h) > 2e9) throw InputError("face " + std::to_string(face) + " would take over 10^9 samples: the step is too fine");
    for (std::int32_t j = 0;; ++j) {
      const double v = (j + 0.5) * h;
      if (v > f.H) break;
      const double ulo = f.cu * v / f.H;
      const double uhi = f.L - (f.L - f.cu) * v / f.H;
      const auto ilo = static_cast<std::int32_t>(std::ceil(ulo / h - 0.5));
      const auto ihi = static_cast<std::int32_t>(std::floor(uhi / h - 0.5));
      for (std::int32_t i = std::max(ilo, 0); i <= ihi; ++i) {
        const double u = (i + 0.5) * h;
        out.push_back({f.o + f.U * u + f.V * v, h2, i, j});
      }
    }
  }
  if (out.size() != before) {
    // The face's samples share its area (SPEC.md): exact for the face.
    const double w = area / static_cast<double>(out.size() - before);
    for (std::size_t s = before; s < out.size(); ++s) out[s].weight = w;
    return;
  }
  // No lattice point inside: one sample with probability min(1, area / h^2), standing for
  // max(area, h^2) (a sliver larger than h^2 is always sampled, and weighs its area).
  if (!(area > 0) || sp.rng.uniform(face, 0) >= area / h2) return;
  const Vec3 p = uniform_point(t, sp.rng.uniform(face, 1), sp.rng.uniform(face, 2));
  std::int32_t i = 0, j = 0;
  if (f.valid) {
    std::int32_t w, hh;
    raster_size(f, h, w, hh);
    i = std::clamp(static_cast<std::int32_t>(std::floor(dot(p - f.o, f.U) / h)), 0, w - 1);
    j = std::clamp(static_cast<std::int32_t>(std::floor(dot(p - f.o, f.V) / h)), 0, hh - 1);
  }
  out.push_back({p, std::max(area, h2), i, j});
}

void sample_block(const StoredTriangle* faces, std::size_t n, const SamplingParams& sp, SampleBlock& out) {
  out.samples.clear();
  out.face_begin.clear();
  out.normals.clear();
  for (std::size_t f = 0; f < n; ++f) {
    out.face_begin.push_back(static_cast<std::uint32_t>(out.samples.size()));
    sample_triangle(faces[f].v, faces[f].face, sp, out.samples);
    out.normals.push_back(cross(faces[f].v[1] - faces[f].v[0], faces[f].v[2] - faces[f].v[0]));
  }
  out.face_begin.push_back(static_cast<std::uint32_t>(out.samples.size()));
}

std::uint64_t max_samples(const Triangle& t, const SamplingParams& sp) {
  const double h = sp.h;
  if (sp.montecarlo) return static_cast<std::uint64_t>(std::ceil(triangle_area(t) / (h * h))) + 1;
  const FaceFrame f = face_frame(t);
  if (!f.valid) return 1;
  const double rows = std::floor(f.H / h + 0.5) + 1, cols = std::floor(f.L / h) + 2;
  return static_cast<std::uint64_t>(rows * cols) + 1;
}

}  // namespace metro
