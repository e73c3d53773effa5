#include "metro/index/segment_index.h"

#include <algorithm>
#include <cmath>
#include <map>

namespace metro {

double point_segment(const Vec3& p, const Vec3& a, const Vec3& b) {
  const Vec3 d = b - a;
  const double dd = dot(d, d);
  const double t = dd > 0 ? dot(p - a, d) / dd : 0.0;
  if (!(t > 0)) return norm(p - a);
  if (t >= 1) return norm(p - b);
  return norm(p - (a + d * t));
}

namespace {
constexpr std::uint32_t kLeafSize = 4;
// The nodes of the tree over n segments (build's splits), so that they are reserved once:
// each level's counts are two neighbours, so the memo holds two a level.
std::size_t node_count(std::uint32_t n, std::map<std::uint32_t, std::size_t>& memo) {
  if (n <= kLeafSize) return 1;
  const auto at = memo.find(n);
  if (at != memo.end()) return at->second;
  const std::size_t c = 1 + node_count(n / 2, memo) + node_count(n - n / 2, memo);
  memo.emplace(n, c);
  return c;
}
}  // namespace

SegmentIndex::SegmentIndex(std::vector<FeatureSegment> segments) : segments_(std::move(segments)) {
  const auto n = static_cast<std::uint32_t>(segments_.size());
  order_.resize(n);
  std::vector<Vec3> mid(n);
  for (std::uint32_t i = 0; i < n; ++i) {
    order_[i] = i;
    mid[i] = (segments_[i].a + segments_[i].b) * 0.5;
  }
  if (n == 0) return;
  std::map<std::uint32_t, std::size_t> memo;
  nodes_.reserve(node_count(n, memo));
  nodes_.emplace_back();
  build(0, n, mid);
}

// The node of order_[first, first + count), appended with its subtree: a leaf if small,
// else split at the median of the midpoints along the longest side of their box (ties by
// index: nth_element on a total order, so that the tree is a function of the segments).
void SegmentIndex::build(std::uint32_t first, std::uint32_t count, const std::vector<Vec3>& mid) {
  const std::size_t at = nodes_.size();
  nodes_.emplace_back();
  Box3 box, mids;
  for (std::uint32_t i = first; i < first + count; ++i) {
    box.add(segments_[order_[i]].a);
    box.add(segments_[order_[i]].b);
    mids.add(mid[order_[i]]);
  }
  nodes_[at].box = box;
  if (count <= kLeafSize) {
    nodes_[at].first = first;
    nodes_[at].count = count;
    return;
  }
  const Vec3 s = mids.size();
  const int axis = s.x >= s.y && s.x >= s.z ? 0 : (s.y >= s.z ? 1 : 2);
  const std::uint32_t half = count / 2;
  std::nth_element(order_.begin() + first, order_.begin() + first + half, order_.begin() + first + count,
                   [&](std::uint32_t x, std::uint32_t y) {
                     const double mx = mid[x][axis], my = mid[y][axis];
                     return mx != my ? mx < my : x < y;
                   });
  build(first, half, mid);
  nodes_[at].right = static_cast<std::uint32_t>(nodes_.size());
  build(first + half, count - half, mid);
}

SegmentIndex::Hit SegmentIndex::nearest(const Vec3& p, const Vec3& dir) const {
  if (nodes_.empty()) return Hit();
  Hit best;
  best.cos = -1;  // (below any segment's, until one is met)
  const double dir_len = norm(dir);
  auto parallel = [&](const FeatureSegment& s) {
    const Vec3 d = s.b - s.a;
    return dir_len > 0 ? std::fabs(dot(d, dir)) / (norm(d) * dir_len) : 0.0;
  };
  // A box is skipped when its distance is over the best's by more than its rounding (a
  // few ulps: 1e-12 relative is far more), so that no nearer segment is ever missed.
  auto far = [&](const Node& n) {
    const double d2 = box_distance2(n.box, p);
    return d2 > best.distance * best.distance * (1 + 1e-12);
  };
  std::uint32_t stack[128];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& n = nodes_[stack[--top]];
    if (far(n)) continue;
    if (n.count > 0) {
      for (std::uint32_t i = n.first; i < n.first + n.count; ++i) {
        const FeatureSegment& s = segments_[order_[i]];
        const double d = point_segment(p, s.a, s.b);
        if (d > best.distance) continue;
        const double c = parallel(s);
        if (d < best.distance || c > best.cos || (c == best.cos && order_[i] < best.segment)) best = {d, order_[i], c};
      }
      continue;
    }
    // The nearer child last on the stack: walked first.
    const std::uint32_t l = static_cast<std::uint32_t>(&n - nodes_.data()) + 1, r = n.right;
    const bool left_first = box_distance2(nodes_[l].box, p) <= box_distance2(nodes_[r].box, p);
    stack[top++] = left_first ? r : l;
    stack[top++] = left_first ? l : r;
  }
  return best;
}

}  // namespace metro
