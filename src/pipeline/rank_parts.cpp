// The run file under mpirun: the ranks' parts, joined by rank 0 (rank_parts.h).

#include "pipeline/rank_parts.h"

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

// Rank r's share of n pieces: [first_piece(n, r), first_piece(n, r + 1)), as run_side
// takes it.
std::uint64_t first_piece(std::size_t n, int r) {
  return static_cast<std::uint64_t>(n) * static_cast<std::uint64_t>(r) / static_cast<std::uint64_t>(Cluster::size());
}

static_assert(std::is_trivially_copyable_v<ChunkRange>);

}  // namespace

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
  return first_piece(pieces_[static_cast<int>(side)].size(), Cluster::rank()) + writer_->committed(side);
}

std::vector<ChunkRange> RankParts::plan(Side side, std::vector<ChunkRange> proposed) {
  const int s = static_cast<int>(side);
  std::string mine;
  if (run_) {
    std::lock_guard<std::mutex> l(run_mutex_);
    const std::vector<ChunkRange> p = run_->plan(side, std::move(proposed));
    mine.assign(reinterpret_cast<const char*>(p.data()), p.size() * sizeof(ChunkRange));
  }
  const std::string lead = Cluster::allgather(mine)[0];
  plan_[s].resize(lead.size() / sizeof(ChunkRange));
  if (!lead.empty()) std::memcpy(plan_[s].data(), lead.data(), lead.size());
  std::uint64_t faces = 0;
  for (const ChunkRange& c : plan_[s]) faces += c.count;
  pieces_[s] = plan_pieces(plan_[s], rank_chunk_faces(faces, static_cast<std::uint64_t>(Cluster::size())));
  const auto at = [&](int r) { return pieces_[s].begin() + static_cast<std::ptrdiff_t>(first_piece(pieces_[s].size(), r)); };
  const std::vector<ChunkRange> share(at(Cluster::rank()), at(Cluster::rank() + 1));
  const std::vector<ChunkRange> kept = writer_->plan(side, share);
  const auto same = [](const ChunkRange& a, const ChunkRange& b) {
    return a.first == b.first && a.count == b.count && a.max_samples == b.max_samples;
  };
  if (kept.size() != share.size() || !std::equal(kept.begin(), kept.end(), share.begin(), same))
    throw MismatchError(part_->path() + ": this rank's part of the run was made for other chunks than the run "
                        "file's: remove " + dir_ + " to compute the parts again");
  return pieces_[s];
}

void RankParts::write(ChunkSamples&& chunk) {
  chunk.index -= first_piece(pieces_[static_cast<int>(chunk.side)].size(), Cluster::rank());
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
    for (std::size_t j = q0; j < q; ++j) {
      while (first_piece(pieces.size(), owner + 1) <= j) ++owner;
      ChunkSamples c = part_of(owner).read_chunk(side, j - first_piece(pieces.size(), owner));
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
