#pragma once
// BoundStats: what the certified bound of a side (compare/face_bounds.h) adds to its figures,
// chunk by chunk; merged like the accumulators (maxima, counts), so that it is the same
// for any chunking or resume.

#include <cstdint>

namespace metro {

// A side's (or a chunk's) figures of the bound: the points it evaluated (centroids of faces
// without samples, midpoints) with their largest |e| per class (SideAccumulator::Class
// order), the largest face bound, the faces subdivided, and those left above the target
// when they reached the node cap (their bound is still certified, only looser).
struct BoundStats {
  std::uint64_t points = 0;
  double max[3] = {0, 0, 0};
  double upper = 0;
  std::uint64_t refined = 0;
  std::uint64_t unfinished = 0;

  void add_point(double signed_error);
  void merge(const BoundStats& o);
  static constexpr int kStateWords = 7;
  void to_state(double out[kStateWords]) const;
  static BoundStats from_state(const double in[kStateWords]);
};

}  // namespace metro
