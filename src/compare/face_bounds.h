#pragma once
// The certified upper bound of a side's one-sided distance, face by face (SPEC.md,
// "Bounds"; docs/algorithms.md, "Certified bounds").
//
// For one reference triangle g the distance d(., g) is convex, so over a pivot triangle T it
// is largest at a corner, and e(x, S2) <= d(x, g) for every x: sup_T e <= min over
// candidates g of max over T's corners of d(corner, g) (each d rounded up:
// certified_distance.h). The candidates are the faces that T's samples found nearest (or,
// for a face without samples, its centroid's). Where that bound exceeds the target
// max(threshold, the face's own lower bound) + tolerance, T is split in four at its edges'
// midpoints, level by level, and each part bounded the same way with its parent's best
// face and the nearest faces of the samples inside it as candidates (a part without
// samples has its centroid located: an evaluated point, which raises the lower bound, and
// which goes down into the part's middle part, of the same centroid, with the part).
// `threshold` is a lower bound of the side's maximum known before any face is bounded
// (the pivot's vertices), so that every face's result depends on that face
// alone: the same bits for any chunking, thread count or resume.

#include <algorithm>
#include <cstdint>
#include <vector>

#include "metro/accumulate/bound_stats.h"
#include "metro/core/side.h"
#include "metro/index/certified_distance.h"
#include "metro/index/nearest_index.h"

namespace metro {

struct BoundParams {
  double tolerance = 0;  // model units (> 0)
  double threshold = 0;  // a lower bound of the side's maximum: the vertices'
  double slack = 0;      // per level of subdivision: how far a computed midpoint may be from the real one
  SignFrom sign = SignFrom::pivot;
  double tile = 0;
  // Parts of one face bounded at most: nodes_per_point x (its evaluated points + 1), and
  // never more than node_cap. The work of a side's bounds is then at most
  // nodes_per_point x (samples + 2 faces), whatever the meshes: a fan of 200,000 slivers
  // crossing a grid of reference faces wanted 65,536 parts each. The side sets it from the
  // tolerance (side_runner.cpp: 64 at the default, more below it). (Measured: no face of
  // the Stanford pairs needs more than 43 x its points at 1e-5 of the diagonal.)
  std::uint64_t node_cap = std::uint64_t(1) << 16;
  std::uint64_t nodes_per_point = 64;
};

struct FaceBound {
  double lower = 0, upper = 0;
};

// One thread's bounder (its buffers are reused from face to face).
class FaceBounder {
public:
  FaceBounder(const NearestIndex& index, NearestIndex::Scratch& scratch, const BoundParams& params)
      : index_(index), scratch_(scratch), p_(params) {}

  // Face t (unnormalised normal `normal`), whose n >= 1 evaluated points samples[0, n) (its
  // samples, or its centroid) have signed errors err[0, n) and nearest faces hits[0, n).
  FaceBound bound(const StoredTriangle& t, const Vec3& normal, const Sample* samples, const double* err,
                  const NearestHit* hits, std::size_t n, BoundStats& stats, std::uint64_t& tested);

private:
  struct Candidate {
    std::uint32_t face;
    CertifiedTriangle tri;
    NearestHit hit;  // a point's hit on it: where the queries of points near it start
  };
  struct Node {
    Vec3 p[3];
    std::uint32_t best;  // the parent's best candidate (index into cands_)
    int depth;
    std::uint32_t r0, r1;  // its evaluated points: refs_[r0, r1)
    // A part without points: its located centroid (index into points_, and its
    // candidate), which its middle part, of the same centroid, inherits.
    std::uint32_t located = kNoPoint, located_cand = 0;
  };
  static constexpr std::uint32_t kNoPoint = ~std::uint32_t(0);
  // An evaluated point of the face: its nearest face (index into cands_) and its weights
  // (of the part's first and second corner) in the part it falls in.
  struct Ref {
    std::uint32_t cand;
    std::uint32_t point;  // index into points_
    double a, b;
  };
  // An evaluated point: its position and |error| (computed).
  struct Point {
    Vec3 p;
    double e;
  };
  static constexpr std::size_t kNodeCandidates = 16;  // a part's candidates, at most
  // A subdivision's running figures: the face's lower bound, its parts' largest bound,
  // the parts bounded, whether one was left above the target at the node cap.
  struct Subdivision {
    double lower = 0, upper = 0;
    std::uint64_t nodes = 0, cap = 0;
    bool capped = false;
  };
  double target(double lower) const { return std::max(p_.threshold, lower) + p_.tolerance; }
  // Whether a point bound `u` is taken alone: at most max(threshold, lower), where it
  // cannot raise the side's upper bound above its maximum. Between that and the target the
  // candidates are tried as well, so that the faces near the top keep their tightest bound.
  bool enough(double u, double lower) const { return u <= std::max(p_.threshold, lower); }
  // The candidate of a hit (added to cands_ if new).
  std::uint32_t candidate(const NearestHit& hit);
  // The distinct nearest faces of the n points into cands_, each point's into point_cand_.
  void point_candidates(const NearestHit* hits, std::size_t n);
  // The level's parts bounded (those without points get their centroid located first);
  // the ones above the target listed in split_.
  void bound_level(const Vec3& normal, Subdivision& sd, BoundStats& stats, std::uint64_t& tested);
  // The parts of split_, each in four, their points with them: the next level.
  void split_level();
  // min over the candidates `c` of max over the corners of d_up(corner, g): the bound and
  // the candidate that gives it.
  double corners_bound(const Vec3* corners, const std::uint32_t* c, std::size_t nc, std::uint32_t& best) const;
  // The 1-Lipschitz bound from one evaluated point x of nearest face g: for every y of
  // the part, e(y) <= d(x, g) + max over the corners c of |c - x|, rounded up.
  static double point_bound(const Vec3* corners, const Vec3& x, const CertifiedTriangle& g);
  // Of the points refs_[r0, r1), the one whose computed |error| plus distance to the
  // farthest corner is least (the one to certify).
  std::uint32_t best_point(const Vec3* corners, std::uint32_t r0, std::uint32_t r1) const;
  const NearestIndex& index_;
  NearestIndex::Scratch& scratch_;
  BoundParams p_;
  std::vector<Candidate> cands_;
  std::vector<std::uint32_t> pick_;
  struct Slot {
    std::uint32_t stamp = 0, face = 0, cand = 0;
  };
  std::vector<Slot> slots_;  // face id -> candidate, for the current face's stamp
  std::uint32_t stamp_ = 0;
  std::vector<std::uint32_t> point_cand_;                          // each point's candidate
  std::vector<Node> level_, next_;
  std::vector<std::size_t> split_;  // the level's parts to split
  std::vector<Ref> refs_, next_refs_;
  std::vector<Point> points_;
  std::vector<std::uint8_t> part_;  // a node's points' parts
  PointBatch batch_;  // the level's centroids of parts without points
};

}  // namespace metro
