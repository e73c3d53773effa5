#pragma once
// The corners of an indexed mesh's faces for the ingest's faces' pass (ingest.cpp): in
// face order from the vertex window or the sort, as the first pass found them, or any
// face's at once when all of them are in memory. Private to the ingest stage.

#include <oneapi/tbb/enumerable_thread_specific.h>
#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <cstring>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "metro/core/error.h"
#include "metro/core/vec.h"
#include "metro/ingest/external_sort.h"
#include "ingest/ingest_records.h"
#include "ingest/topology.h"
#include "ingest/vertex_ranges.h"
#include "ingest/vertex_window.h"

namespace metro::detail {

// A corner record with its vertex's coordinates (through memcpy: DerefRec<double>'s are
// not aligned).
template <class T>
DerefRec<T> deref_record(std::uint64_t fc, std::uint32_t v, const Vec3& p) {
  DerefRec<T> d;
  d.fc = fc;
  d.v = v;
  const T c[3] = {static_cast<T>(p.x), static_cast<T>(p.y), static_cast<T>(p.z)};
  std::memcpy(d.p, c, sizeof c);
  return d;
}

// The corners in face order (3 face + corner). An indexed mesh's from its faces' spool:
// those that the first pass found in the vertex window from a second window over the same
// faces (the same rule, the same corners: vertex_window.h), the others from the sort; a
// soup's all from the sort.
template <class T>
class FaceCorners {
public:
  // With `positions` (every vertex's coordinates in memory: the stars in memory), the
  // window's corners are taken from there, the same coordinates with no second read.
  // `consuming`: the window is the vertex file's last reader (vertex_window.h).
  // With `ranges` (vertex_ranges.h), the corners outside the window come from there
  // instead of the sort.
  // Renumbered ranges give every corner, with its vertex's new number; the positions of
  // the vertices, met in the order of those numbers at their first reference, then go to
  // `renumbered_vertices` (the vertex file of the new numbers).
  FaceCorners(Spool<FaceRec>* spool, const std::string& vertex_path, std::size_t window, std::uint64_t vertices,
              ExternalSorter<DerefRec<T>>& sorted, const Vec3* positions = nullptr, bool consuming = true,
              VertexRanges<T>* ranges = nullptr, RecordWriter<Vec3>* renumbered_vertices = nullptr)
      : spool_(spool), sorted_(sorted), positions_(positions), ranges_(ranges), renumbered_(renumbered_vertices) {
    if (!spool_ || positions_ || (ranges_ && ranges_->renumbered())) return;
    window_ = std::make_unique<VertexWindow>(vertex_path, window, consuming);
    window_->set_available(vertices);
  }
  bool next(DerefRec<T>& out) {
    if (!spool_) return sorted_.next(out);
    if (k_ == 3) {
      if (!spool_->next(face_)) return false;
      k_ = 0;
    }
    const int k = k_++;
    const std::uint64_t fc = 3 * f_ + static_cast<std::uint64_t>(k);
    if (k_ == 3) ++f_;
    if (ranges_ && ranges_->renumbered()) {
      std::uint32_t id;
      const Vec3 p = ranges_->next_numbered(face_.v[k], id);
      if (first_reference(face_, k)) {
        if (id != numbered_++) throw InternalError("a vertex renumbered out of order");
        if (renumbered_) renumbered_->push(p);
      }
      out = deref_record<T>(fc, id, p);
      return true;
    }
    if (!(face_.in_window >> k & 1)) {
      if (!ranges_) return sorted_.next(out);
      out = deref_record<T>(fc, face_.v[k], ranges_->next(face_.v[k]));
      return true;
    }
    Vec3 p;
    if (positions_) p = positions_[face_.v[k]];
    else if (!window_->find(face_.v[k], p)) throw InternalError("a corner left the vertex window");
    out = deref_record<T>(fc, face_.v[k], p);
    return true;
  }

private:
  Spool<FaceRec>* spool_;
  ExternalSorter<DerefRec<T>>& sorted_;
  const Vec3* positions_;
  VertexRanges<T>* ranges_;
  RecordWriter<Vec3>* renumbered_;
  std::uint64_t numbered_ = 0;
  std::unique_ptr<VertexWindow> window_;
  FaceRec face_{};
  int k_ = 3;
  std::uint64_t f_ = 0;
};

// The faces' pass with everything in memory: the faces (the spool's, faces[0, n)), every
// vertex's coordinates (positions, with every corner in the vertex window), the stars (their
// StarFace to star_faces[f]) and no store. Any face's corners are at hand, so blocks of
// faces are settled on all threads with no pipeline and its hand-overs between threads (on
// two threads that was slower than one). The sums are exact; the faces with a repeated
// vertex give their duplicates' keys to `dups`, in no fixed order (they are sorted next).
// `progress` (faces done) is called on the calling thread, and may throw.
template <class T>
void faces_in_memory(const FaceRec* faces, std::uint64_t n, const Vec3* positions, const Vec3& origin, const Box3& box,
                     StarFace* star_faces, tbb::enumerable_thread_specific<FaceSums>& sums, std::vector<DupRec>& dups,
                     const std::function<void(std::uint64_t)>& progress) {
  constexpr std::uint64_t kBlock = 4096;
  tbb::enumerable_thread_specific<std::vector<DupRec>> local_dups;
  std::atomic<std::uint64_t> done{0};
  const int caller = tbb::this_task_arena::current_thread_index();
  tbb::parallel_for(std::uint64_t(0), (n + kBlock - 1) / kBlock, [&](std::uint64_t b) {
    FaceSums& sum = sums.local();
    std::vector<DupRec>& d = local_dups.local();
    FaceRecords<T> out;
    const std::uint64_t f1 = std::min(n, (b + 1) * kBlock);
    for (std::uint64_t f = b * kBlock; f < f1; ++f) {
      DerefRec<T> c[3];
      for (int k = 0; k < 3; ++k) c[k] = deref_record<T>(3 * f + k, faces[f].v[k], positions[faces[f].v[k]]);
      face_records<T>(c, static_cast<std::uint32_t>(f), origin, box, false, out, sum, &star_faces[f]);
      if (!out.distinct) d.push_back(out.dup);
    }
    done += f1 - b * kBlock;
    if (tbb::this_task_arena::current_thread_index() == caller) progress(done.load());
  });
  for (const std::vector<DupRec>& d : local_dups) dups.insert(dups.end(), d.begin(), d.end());
}

}  // namespace metro::detail
