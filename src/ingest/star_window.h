#pragma once
// The stars of a file in scan order, made in the faces' pass with no sort (ingest.cpp).
// Private to the ingest stage.
//
// The vertex window (vertex_window.h) dereferences a corner with no sort when its vertex
// is within `window` vertices of the front (the largest index referred to so far, plus
// one). A corner's lag is front - 1 - v as the first pass meets it. A vertex all of whose
// corners lag less than the star window (window_for) is *local*, and L is the largest lag
// of a local corner. Once the front has passed v + L + 1, no corner of a local v comes any
// more (it would lag more than L), so v's star is whole and one_star (topology.h) settles
// it then, in the faces' pass, from records held in memory: about L vertices' worth, a
// row of a scan. The other vertices (`nonlocal`, a bit each, set by the first pass and
// the join) take the stars' external sort as before, and sorted_stars settles them after
// the pass. Each vertex's star is settled once, by one path or the other, from the same
// records: one_star's figures are sums and counts, its pairs sorted by its own keys, so
// that nothing depends on the path (topology.h).
//
// The front here is the largest local vertex met, plus one: at most the first pass's
// front (every corner of a local vertex moved or met that front), so that a star is never
// taken as whole too early. A star whose own position the ring has lost (a front that
// jumped by a ring in one face) goes to the sort whole; a star's feature edge whose higher
// end the ring lacks goes to the lengths' join (feature_lengths, topology.h); when the
// held records outgrow their memory, they all go to the sort, their vertices made
// nonlocal.

#include <cstdint>
#include <functional>
#include <vector>

#include "metro/core/vec.h"
#include "metro/ingest/external_sort.h"
#include "ingest/ingest_records.h"
#include "ingest/topology.h"

namespace metro::detail {

class StarWindow {
public:
  // The star window for a memory share of `bytes` (records and positions): the lag whose
  // records would fill it, at most `window` (the vertex window's).
  static std::uint64_t window_for(std::size_t bytes, std::uint64_t window);

  // For local corners lagging at most `lag`, over `nonlocal` (a bit a vertex, which spills
  // add to), within `bytes`; the nonlocal stars' records to `sorted`, the pairs and
  // features of settled stars to hand_over(part), parts in vertex order.
  StarWindow(std::uint64_t lag, std::size_t bytes, std::vector<std::uint64_t>& nonlocal, double cos_crease,
             ExternalSorter<StarRec>& sorted, std::function<void(StarSums&)> hand_over);

  bool local(std::uint32_t v) const { return !(nonlocal_[v >> 6] >> (v & 63) & 1); }

  // A face's three corners, in face order; `star` its three star records, or null when
  // its vertices are not distinct.
  template <class T>
  void face(const DerefRec<T>* c, const StarRec* star) {
    for (int k = 0; k < 3; ++k) {
      // (a local vertex only: it is near the front, where the held stars are)
      const std::uint32_t v = c[k].v;
      if (!local(v)) continue;
      const std::size_t slot = v & mask_;
      pos_[slot] = {static_cast<double>(c[k].p[0]), static_cast<double>(c[k].p[1]), static_cast<double>(c[k].p[2])};
      tag_[slot] = v;
      if (v >= front_) front_ = std::uint64_t(v) + 1;
    }
    if (star) {
      for (int k = 0; k < 3; ++k) {
        if (local(star[k].v)) held_.push_back(star[k]);
        else sorted_.push(star[k]);
      }
    }
    if (front_ >= settle_at_ || held_.size() > held_max_) settle();
  }
  // After the last face: settles every star held, and gives back the memory (the figures
  // stay).
  void finish();

  const StarSums& total() const { return total_; }
  const StarCensus& census() const { return census_; }
  std::uint64_t settled_records() const { return settled_; }

private:
  void settle();
  void gather_below(std::uint64_t bound, std::vector<std::size_t>& starts);
  void settle_below(std::uint64_t bound);
  void spill();

  std::uint64_t window_;  // L + 1: v is whole once the front is past v + window_
  std::vector<std::uint64_t>& nonlocal_;
  double cos_crease_;
  ExternalSorter<StarRec>& sorted_;
  std::function<void(StarSums&)> hand_over_;
  std::uint64_t mask_ = 0;
  std::vector<Vec3> pos_;             // a vertex's position at slot v & mask_...
  std::vector<std::uint32_t> tag_;    // ...when tag_ there is v
  std::vector<StarRec> held_;         // the records of the local stars not yet whole
  std::vector<StarRec> whole_;        // a settling's whole stars, by vertex
  std::vector<std::uint32_t> count_;  // their counting sort's
  std::uint64_t low_ = 0;             // every held vertex is at least this
  std::size_t held_max_ = 0;
  std::uint64_t step_ = 0;  // the front's advance from one settling to the next
  std::uint64_t front_ = 0, settle_at_ = 0;
  std::uint64_t settled_ = 0;
  StarSums total_;
  StarCensus census_;
};

}  // namespace metro::detail
