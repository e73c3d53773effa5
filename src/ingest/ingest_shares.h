#pragma once
// The ingest's memory shares (ingest.cpp): fractions of its budget, given to the buffers
// alive at the same time, pass by pass (docs/memory.md). Private to the ingest stage.

namespace metro::detail {

struct Shares {
  // Fractions of the budget given to the buffers that are alive at the same time.
  static constexpr double window = 0.06;      // passes 1 and 3: the vertex window,
  static constexpr double spool = 0.06;       // the faces' spool (in memory),
  static constexpr double read_sort = 0.66;   // pass 1: corners outside the window by vertex
  static constexpr double join_merge = 0.25;  // pass 2: merging them...
  static constexpr double deref_sort = 0.55;  // ...into corners by face (or, once pass 1's sort
  static constexpr double vertex_ranges = 0.80;  // would spill, a range of vertices at a time)
  static constexpr double deref_merge = 0.10;  // pass 3: merging those...
  static constexpr double star_sort = 0.35;   // ...into stars (or, with the star window,
  static constexpr double star_window = 0.10;  // its held records and positions,
  static constexpr double window_pairs = 0.10;  // the union-finds of its stars' face pairs,
  static constexpr double window_features = 0.05;  // their feature edges, and the rest's sort),
  static constexpr double dup_sort = 0.05;    // duplicate keys,
  static constexpr double soup_sort = 0.30;   // and the store
  static constexpr double star_merge = 0.15;  // pass 4: stars...
  static constexpr double pair_sort = 0.20;   // ...into face pairs,
  static constexpr double feature_sort = 0.10;  // feature edges by their higher end
  static constexpr double star_range = 0.02;    // and the vertices of a block of stars
  static constexpr double pair_merge = 0.10;  // pass 5: union-find
  static constexpr double union_find = 0.20;  // each of the two
};

}  // namespace metro::detail
