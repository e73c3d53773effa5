#include "ingest/star_window.h"

#include <oneapi/tbb/parallel_for.h>

#include <algorithm>
#include <limits>

#include "metro/ingest/radix_sort.h"

namespace metro::detail {

namespace {

constexpr std::uint32_t kNoVertex = std::numeric_limits<std::uint32_t>::max();  // (vertices are fewer)
constexpr std::size_t kParts = 16;  // a settling's stars cut in parts, whatever the threads
constexpr std::size_t kSlotBytes = sizeof(Vec3) + sizeof(std::uint32_t);

constexpr std::uint64_t kStep = 2048;  // the least advance of the front between settlings

std::uint64_t step_for(std::uint64_t window) { return std::max(kStep, window / 4); }

// The ring's slots: at least twice the window and a step, so that a vertex's position is
// still there when its star is settled (unless one face moved the front by a ring).
std::uint64_t ring_for(std::uint64_t window) {
  std::uint64_t c = 4096;
  while (c < 2 * (window + step_for(window))) c <<= 1;
  return c;
}

// A held record's bytes: its place in a vector that may double, its copy when its star is
// settled, and the counting sort's counts (at most one a record).
constexpr std::size_t kHeldBytes = 3 * sizeof(StarRec) + sizeof(std::uint32_t);

}  // namespace

// A window of W vertices (W at least 4 steps): a ring of at most 5 W slots; about 1.25 W
// vertices' records held, 6 a vertex.
std::uint64_t StarWindow::window_for(std::size_t bytes, std::uint64_t window) {
  const std::uint64_t w = bytes / (5 * kSlotBytes + 15 * kHeldBytes / 2);
  return std::clamp<std::uint64_t>(w, 1024, std::max<std::uint64_t>(window, 1024));
}

StarWindow::StarWindow(std::uint64_t lag, std::size_t bytes, std::vector<std::uint64_t>& nonlocal, double cos_crease,
                       ExternalSorter<StarRec>& sorted, std::function<void(StarSums&)> hand_over)
    : window_(lag + 1),
      nonlocal_(nonlocal),
      cos_crease_(cos_crease),
      sorted_(sorted),
      hand_over_(std::move(hand_over)) {
  const std::uint64_t ring = ring_for(window_);
  mask_ = ring - 1;
  pos_.resize(ring);
  tag_.assign(ring, kNoVertex);
  const std::size_t ring_bytes = ring * kSlotBytes;
  held_max_ = std::max<std::size_t>(bytes > ring_bytes ? (bytes - ring_bytes) / kHeldBytes : 0, 1 << 12);
  step_ = step_for(window_);
  settle_at_ = window_ + step_;
}

void StarWindow::finish() {
  settle_below(std::numeric_limits<std::uint64_t>::max());
  std::vector<Vec3>().swap(pos_);
  std::vector<std::uint32_t>().swap(tag_);
  std::vector<StarRec>().swap(held_);
  std::vector<StarRec>().swap(whole_);
  std::vector<std::uint32_t>().swap(count_);
}

// Every step of the front's advance (L / 4 or more, so that a record is moved at most
// about four times before its star is whole), or when the held records outgrow
// their memory: then spilled if they still do.
void StarWindow::settle() {
  if (front_ > window_) {
    settle_below(front_ - window_);
    settle_at_ = front_ + step_;
  }
  if (held_.size() > held_max_) spill();
}

// The whole stars (v < bound: every held v is at least low_, the last bound, and below the
// front) into whole_, by vertex, the others kept in held_ in their order: by counting
// when the vertices span no more than the records (a file in scan order), else sorted.
void StarWindow::gather_below(std::uint64_t bound, std::vector<std::size_t>& starts) {
  const std::uint64_t hi = std::min(bound, front_);
  starts.clear();
  if (hi <= low_) {
    whole_.clear();
    return;
  }
  const std::uint64_t range = hi - low_;
  std::size_t kept = 0;
  if (range <= held_.size()) {
    count_.assign(static_cast<std::size_t>(range) + 1, 0);
    for (const StarRec& r : held_)
      if (r.v < hi) ++count_[r.v - low_ + 1];
    for (std::size_t i = 0; i < range; ++i) {
      if (count_[i + 1] > 0) starts.push_back(count_[i]);
      count_[i + 1] += count_[i];
    }
    whole_.resize(count_[range]);  // (not cleared first: only what it grows by is zeroed)
    for (const StarRec& r : held_) {
      if (r.v < hi) whole_[count_[r.v - low_]++] = r;
      else held_[kept++] = r;
    }
  } else {
    whole_.clear();
    for (const StarRec& r : held_) {
      if (r.v < hi) whole_.push_back(r);
      else held_[kept++] = r;
    }
    radix_sort(whole_.data(), whole_.data() + whole_.size(),
               [](const StarRec& a, const StarRec& b) { return a.v < b.v; });
    for (std::size_t i = 0; i < whole_.size(); ++i)
      if (i == 0 || whole_[i].v != whole_[i - 1].v) starts.push_back(i);
  }
  held_.resize(kept);
  if (!whole_.empty()) starts.push_back(whole_.size());
}

void StarWindow::settle_below(std::uint64_t bound) {
  std::vector<std::size_t> starts;
  gather_below(bound, starts);
  low_ = std::max(low_, std::min(bound, front_));
  if (whole_.empty()) return;
  const StarRec* const first = whole_.data();
  const std::size_t n = starts.size() - 1;
  const Positions pos{pos_.data(), 0, 0, tag_.data(), mask_};
  // A star whose vertex the ring has lost: to the sort, whole (its vertex has no more).
  std::vector<std::uint8_t> lost(n, 0);
  std::size_t to_sort = 0;
  for (std::size_t q = 0; q < n; ++q) {
    const std::size_t s0 = starts[q], s1 = starts[q + 1];
    if (pos.has(first[s0].v)) continue;
    lost[q] = 1;
    to_sort += s1 - s0;
    for (std::size_t i = s0; i < s1; ++i) sorted_.push(first[i]);
  }
  StarSums parts[kParts];
  tbb::parallel_for(std::size_t(0), kParts, [&](std::size_t part) {
    thread_local StarBuffers buf;
    for (std::size_t q = n * part / kParts; q < n * (part + 1) / kParts; ++q)
      if (!lost[q]) one_star(first + starts[q], starts[q + 1] - starts[q], cos_crease_, buf, parts[part], pos);
  });
  for (std::size_t q = 0; q < n; ++q)
    if (!lost[q]) census_.add(starts[q + 1] - starts[q], first[starts[q]].v);
  for (StarSums& part : parts) {
    total_.add(part);
    hand_over_(part);
  }
  settled_ += whole_.size() - to_sort;
}

void StarWindow::spill() {
  for (const StarRec& r : held_) {
    nonlocal_[r.v >> 6] |= std::uint64_t(1) << (r.v & 63);
    sorted_.push(r);
  }
  held_.clear();
}

}  // namespace metro::detail
