// The run file under mpirun: the ranks' parts, joined by rank 0 (rank_parts.h).

#include "pipeline/rank_parts.h"

#include <algorithm>
#include <cstring>
#include <type_traits>

#include "metro/core/cluster.h"
#include "metro/core/error.h"
#include "metro/core/timer.h"

namespace metro {

std::vector<ChunkRange> plan_pieces(const std::vector<ChunkRange>& plan, std::uint64_t faces) {
  std::vector<ChunkRange> pieces;
  for (const ChunkRange& c : plan) {
    const std::uint64_t n = (c.count + faces - 1) / faces;
    for (std::uint64_t i = 0; i < n; ++i) {
      const std::uint64_t f0 = c.count * i / n, f1 = c.count * (i + 1) / n;
      pieces.push_back({c.first + f0, f1 - f0, c.max_samples});
    }
  }
  return pieces;
}

std::string rank_dir(const std::string& dir, int rank, int ranks) {
  return dir + "/rank-" + std::to_string(rank) + "-of-" + std::to_string(ranks);
}

namespace {

// Rank r's share of the pieces [from, n): [share_start(n, from, r), share_start(n, from, r + 1)),
// as run_side takes it of the pieces it is given.
std::uint64_t share_start(std::uint64_t n, std::uint64_t from, int r) {
  return from + (n - from) * static_cast<std::uint64_t>(r) / static_cast<std::uint64_t>(Cluster::size());
}

bool same_range(const ChunkRange& a, const ChunkRange& b) {
  return a.first == b.first && a.count == b.count && a.max_samples == b.max_samples;
}

static_assert(std::is_trivially_copyable_v<ChunkRange>);

}  // namespace

std::uint64_t RankParts::share_begin(int s, int r) const { return share_start(pieces_[s].size(), shared_from_[s], r); }

RankParts::RankParts(RunFile* run, std::unique_ptr<RunFile> part, std::string dir)
    : run_(run), part_(std::move(part)), writer_(std::make_unique<RunSink>(*part_)), dir_(std::move(dir)) {}

RankParts::~RankParts() {
  if (background_.valid()) background_.wait();
}

void RankParts::join_in_background(Side side, const VertexMaxima& v, const Control& ctl) {
  if (!run_) return;
  quiet_.progress = nullptr;
  quiet_.cancel = ctl.cancel;
  background_ = std::async(std::launch::async, [this, side, v] { join(side, v, quiet_, side_name(side)); });
}

void RankParts::joined() {
  if (background_.valid()) background_.get();
}

std::uint64_t RankParts::committed(Side side) const {
  const int s = static_cast<int>(side);
  return share_begin(s, Cluster::rank()) - shared_from_[s] + writer_->committed(side);
}

SideAccumulator RankParts::committed_accumulator(Side side) const {
  SideAccumulator a = writer_->committed_accumulator(side);
  if (run_) a.merge(before_[static_cast<int>(side)]);
  return a;
}

BoundStats RankParts::committed_bounds(Side side) const {
  BoundStats b = writer_->committed_bounds(side);
  if (run_) b.merge(before_bounds_[static_cast<int>(side)]);
  return b;
}

std::vector<ChunkRange> RankParts::plan(Side side, std::vector<ChunkRange> proposed) {
  const int s = static_cast<int>(side);
  const int me = Cluster::rank();
  // Rank 0's run file: its chunks joined already, then its plan.
  std::string mine;
  if (run_) {
    std::lock_guard<std::mutex> l(run_mutex_);
    const std::vector<ChunkRange> p = run_->plan(side, std::move(proposed));
    const std::uint64_t joined = run_->committed(side);
    mine.assign(reinterpret_cast<const char*>(&joined), sizeof joined);
    mine.append(reinterpret_cast<const char*>(p.data()), p.size() * sizeof(ChunkRange));
  }
  const std::string lead = Cluster::allgather(mine)[0];
  std::uint64_t joined = 0;
  std::memcpy(&joined, lead.data(), sizeof joined);
  plan_[s].resize((lead.size() - sizeof joined) / sizeof(ChunkRange));
  if (!plan_[s].empty()) std::memcpy(plan_[s].data(), lead.data() + sizeof joined, lead.size() - sizeof joined);
  std::uint64_t faces = 0;
  for (const ChunkRange& c : plan_[s]) faces += c.count;
  const std::vector<ChunkRange>& pieces = pieces_[s] =
      plan_pieces(plan_[s], rank_chunk_faces(faces, static_cast<std::uint64_t>(Cluster::size())));
  // Each chunk's first piece, c = 0 .. joined.
  std::vector<std::uint64_t> chunk_piece(joined + 1, pieces.size());
  for (std::uint64_t c = 0, q = 0; c <= joined && c < plan_[s].size(); ++c) {
    while (q < pieces.size() && pieces[q].first < plan_[s][c].first) ++q;
    chunk_piece[c] = q;
  }
  // The chunks c from which this rank's part, if it holds a plan of the side (an earlier
  // run's), holds its share; every rank's verdicts, and the largest c they all take.
  std::string ok(joined + 1, '1');
  writer_->flush();  // (the part is read here, not through its writer thread)
  if (part_->planned(side) > 0) {
    const std::vector<ChunkRange> kept = part_->plan(side, {});
    const auto at = std::lower_bound(pieces.begin(), pieces.end(), kept.front().first,
                                     [](const ChunkRange& r, std::uint64_t f) { return r.first < f; });
    const auto j0 = static_cast<std::uint64_t>(at - pieces.begin());
    const bool held = j0 + kept.size() <= pieces.size() && std::equal(kept.begin(), kept.end(), at, same_range);
    for (std::uint64_t c = 0; c <= joined; ++c) {
      const std::uint64_t b = share_start(pieces.size(), chunk_piece[c], me);
      ok[c] = held && b == j0 && share_start(pieces.size(), chunk_piece[c], me + 1) - b == kept.size() ? '1' : '0';
    }
  }
  const std::vector<std::string> all = Cluster::allgather(ok);
  std::uint64_t from = joined + 1;
  for (std::uint64_t c = joined + 1; c-- > 0 && from > joined;)
    if (std::all_of(all.begin(), all.end(), [c](const std::string& v) { return v[c] == '1'; })) from = c;
  if (from > joined)
    throw MismatchError(dir_ + ": the ranks' parts of the run hold other shares of the chunks than any that the run "
                        "file allows: remove " + dir_ + " to compute the parts again");
  shared_from_[s] = chunk_piece[from];
  if (run_) {
    std::lock_guard<std::mutex> l(run_mutex_);
    before_[s] = run_->committed_accumulator(side, from);
    before_bounds_[s] = run_->committed_bounds(side, from);
  }
  // (A part that held a plan holds this share, by the verdicts above; a new part keeps it.)
  writer_->plan(side, std::vector<ChunkRange>(pieces.begin() + static_cast<std::ptrdiff_t>(share_begin(s, me)),
                                              pieces.begin() + static_cast<std::ptrdiff_t>(share_begin(s, me + 1))));
  return std::vector<ChunkRange>(pieces.begin() + static_cast<std::ptrdiff_t>(shared_from_[s]), pieces.end());
}

void RankParts::write(ChunkSamples&& chunk) {
  const int s = static_cast<int>(chunk.side);
  chunk.index -= share_begin(s, Cluster::rank()) - shared_from_[s];
  writer_->write(std::move(chunk));
}

std::optional<VertexMaxima> RankParts::stored_vertices(Side side) const {
  std::optional<VertexMaxima> v = writer_->stored_vertices(side);
  for (const std::string& r : Cluster::allgather(v ? "1" : "0"))
    if (r != "1") return std::nullopt;
  return v;
}

bool RankParts::side_done(Side side) const {
  bool done = false;
  if (run_) {
    std::lock_guard<std::mutex> l(run_mutex_);
    done = run_->side_done(side);
  }
  return Cluster::allgather(done ? "1" : "0")[0] == "1";
}

const RunFile& RankParts::part_of(int rank) const {
  if (rank == Cluster::rank()) return *part_;
  if (rank != other_rank_) {
    other_.reset();
    other_ = RunFile::open_read(rank_dir(dir_, rank, Cluster::size()) + "/part.h5");
    other_rank_ = rank;
  }
  return *other_;
}

void RankParts::join(Side side, const VertexMaxima& v, const Control& ctl, const char* what) {
  if (!run_) return;
  const Stopwatch clock;
  const int s = static_cast<int>(side);
  // (Another rank's part opened for the previous side shows that side's commits only.)
  other_.reset();
  other_rank_ = -1;
  {
    std::lock_guard<std::mutex> l(run_mutex_);
    if (!run_->stored_vertices(side)) run_->store_vertices(side, v);
  }
  std::unique_lock<std::mutex> lock(run_mutex_, std::defer_lock);
  const std::vector<ChunkRange>& plan = plan_[s];
  const std::vector<ChunkRange>& pieces = pieces_[s];
  int owner = 0;
  std::size_t q = 0;
  ctl.begin(std::string(what) + ": joining the ranks' parts", plan.size(), "chunks");
  for (std::uint64_t k = 0; k < plan.size(); ++k) {
    const std::size_t q0 = q;
    while (q < pieces.size() && pieces[q].first < plan[k].first + plan[k].count) ++q;
    lock.lock();
    const bool have = k < run_->committed(side);
    lock.unlock();
    if (have) continue;
    ChunkSamples out;
    out.side = side;
    out.index = k;
    out.range = plan[k];
    // (A chunk not joined yet is at or after the first chunk the ranks share.)
    for (std::size_t j = q0; j < q; ++j) {
      while (share_begin(s, owner + 1) <= j) ++owner;
      ChunkSamples c = part_of(owner).read_chunk(side, j - share_begin(s, owner));
      if (j == q0) {
        out.accumulator = std::move(c.accumulator);
        out.certified = c.certified;
      } else {
        out.accumulator.merge(c.accumulator);
        out.certified.merge(c.certified);
      }
      out.samples.append(c.samples);
      out.faces.append(c.faces);
      out.bounds.add(c.bounds);
    }
    lock.lock();
    run_->commit(std::move(out));
    lock.unlock();
    ctl.update(k + 1);
    if (ctl.cancelled()) throw Interrupted();
  }
  ctl.end();
  join_seconds_ = clock.seconds();
}

}  // namespace metro
