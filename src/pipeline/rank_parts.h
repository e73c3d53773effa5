#pragma once
// The run file under mpirun (docs/distributed.md, "The run file"). Every rank commits its
// share of a side to a part of its own, RUN.h5.tmp/rank-R-of-N/part.h5: a run file like
// any other whose chunks are the rank's pieces of one process's chunks (each chunk cut into
// pieces of at most rank_chunk_faces faces, the pieces shared among the ranks as
// consecutive runs), numbered from 0. When a side's pieces are all committed, rank 0, the
// one writer of the run file, joins each chunk's pieces, in chunk order, into the chunk one
// process would have committed: the samples and face rows one after the other, the exact
// accumulators and bound figures added, the boxes joined. The run file is thus one
// process's, bit for bit, whatever N; a killed job resumes from its parts and from what the
// run file had committed (with any N: the parts of another N are not used).

#include <cstdint>
#include <future>
#include <mutex>
#include <memory>
#include <string>
#include <vector>

#include "metro/compare/chunk_sink.h"
#include "metro/core/control.h"
#include "metro/run/run_file.h"
#include "pipeline/run_sink.h"

namespace metro {

// Each chunk of `plan` cut into pieces of at most `faces` faces, as even as may be (each
// piece's max_samples is its chunk's: a bound).
std::vector<ChunkRange> plan_pieces(const std::vector<ChunkRange>& plan, std::uint64_t faces);

// Rank r's part's path: `dir`/rank-r-of-N/part.h5 (`dir`: the run's kept directory).
std::string rank_dir(const std::string& dir, int rank, int ranks);

class RankParts final : public ChunkSink {
public:
  // `run`: the run file (rank 0's; nullptr on the others); `part`: this rank's part;
  // `dir`: where every rank's part is (a file system that rank 0 sees at the same path).
  RankParts(RunFile* run, std::unique_ptr<RunFile> part, std::string dir);
  ~RankParts() override;

  std::uint64_t committed(Side side) const override;
  // This rank's part's; rank 0's with the run file's chunks before the pieces shared.
  SideAccumulator committed_accumulator(Side side) const override;
  BoundStats committed_bounds(Side side) const override;
  // Collective: this rank's part's vertices if every rank's part has them (a job killed
  // between two ranks' stores evaluates them again on all).
  std::optional<VertexMaxima> stored_vertices(Side side) const override;
  void store_vertices(Side side, const VertexMaxima& v) override { writer_->store_vertices(side, v); }
  // Collective: rank 0's run file's plan (kept from an earlier run, or `proposed`), on
  // every rank; returns its pieces from the first chunk the ranks share (below), of which
  // this rank settles its consecutive share. The ranks share the pieces from chunk c, the
  // largest c at most the run file's committed chunks for which every rank's part, if it
  // holds a plan of the side from an earlier run, holds that share: so a resume with the
  // same N takes its parts as they are, and one with another N (fresh parts) leaves out
  // the chunks the run file has joined already.
  std::vector<ChunkRange> plan(Side side, std::vector<ChunkRange> proposed) override;
  void write(ChunkSamples&& chunk) override;
  void flush() override { writer_->flush(); }

  // Collective: whether rank 0's run file has side `side` done.
  bool side_done(Side side) const;
  // After the side's pieces, every rank's committed (the side's collective sums come
  // after its flush): rank 0 joins them into the run file's chunks, from the first it
  // has not committed, and stores the side's vertices `v` there; a phase of `ctl`'s
  // progress, in chunks, named after `what` (the side), stopped between two chunks by
  // `ctl`'s cancel (Interrupted: a resume joins the rest). The other ranks return at once.
  void join(Side side, const VertexMaxima& v, const Control& ctl, const char* what);
  // Rank 0: join() in a thread of its own, while the next side runs (its progress silent,
  // its cancel `ctl`'s); joined() waits for it, throwing what it threw. (The run file is
  // used by one thread at a time: the next side's calls here take turns with the
  // join's commits.) The other ranks: nothing to wait for.
  void join_in_background(Side side, const VertexMaxima& v, const Control& ctl);
  // Whether a join runs in the background, not yet waited for.
  bool joining() const { return background_.valid(); }
  void joined();
  // The seconds of the last join (in the background: its own, beside the next side).
  double join_seconds() const { return join_seconds_; }

private:
  const RunFile& part_of(int rank) const;
  // Rank r's share of side s's pieces begins at piece share_begin(s, r) (of pieces_[s];
  // rank N's is its end).
  std::uint64_t share_begin(int s, int r) const;

  RunFile* run_;
  std::unique_ptr<RunFile> part_;
  std::unique_ptr<RunSink> writer_;
  std::string dir_;
  std::vector<ChunkRange> plan_[2], pieces_[2];
  std::uint64_t shared_from_[2] = {0, 0};  // the first piece the ranks share
  // Rank 0: the run file's sums and bound figures of the chunks before shared_from_.
  SideAccumulator before_[2];
  BoundStats before_bounds_[2];
  mutable std::unique_ptr<RunFile> other_;  // another rank's part, read by rank 0
  mutable int other_rank_ = -1;
  mutable std::mutex run_mutex_;  // run_'s calls: the join's and the next side's
  Control quiet_;
  std::future<void> background_;
  double join_seconds_ = 0;
};

}  // namespace metro
