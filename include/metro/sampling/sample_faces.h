#pragma once
// sample_faces: the pivot's samples, face by face (the paper's section 3).
//
// Scan conversion (the default): a square lattice of spacing h in the face's plane,
// aligned with its longest edge (the lattice origin is that edge's first vertex, u runs
// along the edge, v towards the opposite vertex). Lattice point (i, j) sits at
// ((i + 1/2) h, (j + 1/2) h): the centre of texel (i, j) of the face's error-texture block.
// Every lattice point inside the closed triangle is a sample; the n samples of a face share
// its area (weight area / n each). A face with no lattice point inside (area < h^2, or a
// sliver) gets one sample with probability min(1, area / h^2), uniform in the triangle, of
// weight max(area, h^2) (SPEC.md). Unbiased, and exact wherever a face has a sample.
//
// Monte Carlo (-r): a face of area >= h^2 draws k = floor(area / h^2) samples plus one more
// with the probability of the fraction (k >= 1), uniform in the triangle, each of weight
// area / k; a smaller face one sample with probability area / h^2, of weight h^2.
// Every sample of a face has the same weight.
//
// Every random draw is CounterRng(seed, stream)(face, draw): the samples of a face depend
// only on the face, h and the seed. Units: model units; h = step% x diagonal / 100.

#include <cstdint>
#include <vector>

#include "metro/core/rng.h"
#include "metro/core/vec.h"
#include "metro/ingest/triangle_store.h"

namespace metro {

struct Sample {
  Vec3 p;
  double weight;
  std::int32_t i, j;  // raster index in the face's lattice; for -r: -1, -1
};

// The lattice frame of a face: o + u U + v V, with the triangle (0,0), (L,0), (cu,H).
struct FaceFrame {
  int base = 0;  // index (0..2) of the lattice origin among the face's corners
  Vec3 o, U, V;
  double L = 0, H = 0, cu = 0;
  bool valid = false;  // false for a face with coincident corners
};
FaceFrame face_frame(const Triangle& t);

// Texels of the face's block: ceil(L / h) x ceil(H / h) (at least 1 x 1).
void raster_size(const FaceFrame& f, double h, std::int32_t& width, std::int32_t& height);

struct SamplingParams {
  double h = 0;  // lattice spacing (model units)
  bool montecarlo = false;
  CounterRng rng{0, RngStream::sample_forward};
};

// Appends the samples of triangle `t`, face `face`, to `out`.
void sample_triangle(const Triangle& t, std::uint32_t face, const SamplingParams& params, std::vector<Sample>& out);

// A face's area as the sampler weighs it: |(b - a) x (c - a)| / 2 in double.
inline double triangle_area(const Triangle& t) { return 0.5 * norm(cross(t[1] - t[0], t[2] - t[0])); }

// The samples of a block of consecutive faces of a store, as the side loop takes them:
// face f's samples are samples[face_begin[f], face_begin[f + 1]), its normal
// cross(v1 - v0, v2 - v0) (not normalised) normals[f].
struct SampleBlock {
  std::vector<Sample> samples;
  std::vector<std::uint32_t> face_begin;
  std::vector<Vec3> normals;
};
void sample_block(const StoredTriangle* faces, std::size_t n, const SamplingParams& params, SampleBlock& out);

// An upper bound of the samples sample_triangle can give a face (for memory planning).
std::uint64_t max_samples(const Triangle& t, const SamplingParams& params);

}  // namespace metro
