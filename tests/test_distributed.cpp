// metro under mpirun (docs/distributed.md): the same report as one process, whatever the
// number of ranks, and failures that end every rank with one message. Built when CMake
// finds MPI; the processes are started by Open MPI's mpirun, oversubscribed (more ranks
// than cores), as root too (CI runs as root).

#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <regex>
#include <string>

#include "helpers.h"

using namespace metro::test;

namespace {

std::string mpirun(int ranks) {
  return "OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_rmaps_base_oversubscribe=1 "
         "mpirun -q -np " + std::to_string(ranks);
}

// `metro args` under mpirun: exit code and output, as run_metro gives them.
RunResult run_ranks(int ranks, const std::string& args, const std::string& mpi_options = "") {
  return run_metro(args, mpirun(ranks) + " " + mpi_options);
}

// The backward side's bricks in a report's timing.
double backward_bricks(const std::string& json) {
  const std::size_t t = json.find("\"timing\""), b = json.find("\"backward\"", t), k = json.find("\"bricks\":", b);
  return k == std::string::npos ? -1 : std::stod(json.substr(k + 9));
}

// A shuffled generated scan and its coarse version, in `s`.
void generate(const Scratch& s, int faces, int coarse) {
  const std::string cmd = std::string(METRO_GEN_EXE) + " heightfield --faces " + std::to_string(faces) +
                          " --shuffle --coarse-faces " + std::to_string(coarse) + " --coarse " + s.path("coarse.ply") +
                          " -o " + s.path("scan.ply") + " 2>/dev/null";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
}

// Every figure of the report (all but its timing) is the same with 1 to 4 ranks as
// alone, for scan conversion and -r, in memory and with the other mesh in bricks (the
// ranks settle every N-th chunk of each side; their sums are exact, their percentiles
// found from passes over all of their samples; the samples counted apart by
// --max-distance and --ignore-boundary, counted likewise).
TEST(Distributed, TheSameReportWithOneToFourRanks) {
  Scratch s;
  generate(s, 60000, 3000);
  const std::string meshes = s.path("scan.ply") + " " + s.path("coarse.ply");
  for (const char* options : {"-s", "-s -r --memory-limit 32M", "-s --memory-limit 32M --verify 200",
                              "-s --memory-limit 32M --max-distance 0.05% --ignore-boundary"}) {
    const RunResult alone = run_metro(meshes + " " + options + " --json -");
    ASSERT_EQ(alone.code, 0) << options << ": " << alone.err;
    if (std::strstr(options, "32M")) {
      EXPECT_GT(backward_bricks(alone.out), 1.0) << options << ": the scan in bricks";
    }
    for (int ranks = 1; ranks <= 4; ++ranks) {
      const RunResult r = run_ranks(ranks, meshes + " " + options + " --json -");
      ASSERT_EQ(r.code, 0) << options << ", " << ranks << " ranks: " << r.err;
      EXPECT_EQ(without_timing(r.out), without_timing(alone.out)) << options << ", " << ranks << " ranks";
      // One entry a rank, and the chunks shared among them.
      const std::size_t entries = static_cast<std::size_t>(std::count(r.out.begin(), r.out.end(), '{')) -
                                  static_cast<std::size_t>(std::count(alone.out.begin(), alone.out.end(), '{'));
      EXPECT_EQ(entries, static_cast<std::size_t>(ranks - 1) * 5) << options << ", " << ranks << " ranks";
      // Each rank's bytes by stage add up to its bytes: the sums are the two sides'
      // accumulators, bound states and counts (6,152 bytes a side) sent to every other rank,
      // the vertices' maxima 24 bytes a side.
      if (ranks > 1) {
        const std::regex rank_bytes("\"bytes_sent\": ([0-9]+),\\s*\"bytes_received\": ([0-9]+),\\s*\"bytes_by_stage\": "
                                    "\\{\\s*\"sums\": \\{\\s*\"sent\": ([0-9]+),\\s*\"received\": ([0-9]+)\\s*\\},\\s*"
                                    "\"vertices\": \\{\\s*\"sent\": ([0-9]+),\\s*\"received\": ([0-9]+)\\s*\\},\\s*"
                                    "\"percentiles\": \\{\\s*\"sent\": ([0-9]+),\\s*\"received\": ([0-9]+)");
        int seen = 0;
        for (std::sregex_iterator m(r.out.begin(), r.out.end(), rank_bytes), end; m != end; ++m, ++seen) {
          auto v = [&](int k) { return std::stoull((*m)[k].str()); };
          EXPECT_EQ(v(1), v(3) + v(5) + v(7)) << options << ", " << ranks << " ranks";
          EXPECT_EQ(v(2), v(4) + v(6) + v(8)) << options << ", " << ranks << " ranks";
          EXPECT_EQ(v(3), 2u * 6152u * static_cast<unsigned>(ranks - 1)) << options << ", " << ranks << " ranks";
          EXPECT_EQ(v(5), 2u * 24u * static_cast<unsigned>(ranks - 1)) << options << ", " << ranks << " ranks";
        }
        EXPECT_EQ(seen, ranks) << r.out;
      }
    }
  }
}

// A face index out of range near the end of the file: every rank reads it, rank 0 alone
// says so, in one line naming the file and the byte, and mpirun exits 2 as one process would.
TEST(Distributed, BadInputEndsEveryRankWithOneLine) {
  Scratch s;
  generate(s, 20000, 1000);
  std::string scan = read_file(s.path("scan.ply"));
  const std::int32_t bad = 0x7fffffff;
  std::memcpy(&scan[scan.size() - 4], &bad, 4);  // the last corner of the last face
  const std::string path = s.write("bad.ply", scan);
  const RunResult alone = run_metro(path + " " + s.path("coarse.ply") + " -s");
  ASSERT_EQ(alone.code, 2) << alone.err;
  for (int ranks : {2, 3}) {
    const RunResult r = run_ranks(ranks, path + " " + s.path("coarse.ply") + " -s");
    EXPECT_EQ(r.code, 2) << ranks << " ranks: " << r.err;
    EXPECT_EQ(r.err, alone.err) << ranks << " ranks";
    EXPECT_TRUE(std::regex_match(r.err, std::regex("metro: error: [^\n]*bad\\.ply: byte [0-9]+[^\n]*\n"))) << r.err;
  }
}

// An error of one rank's own (here rank 1's scratch disk, too small for the disk plan,
// checked before any work): that rank says it, naming itself, and ends the job with the
// code one process would give; rank 0, which had no error, says nothing.
TEST(Distributed, AnErrorOfOneRanksOwnEndsTheJobWithItsLine) {
  Scratch s;
  generate(s, 200000, 2000);
  const std::string args = s.path("scan.ply") + " " + s.path("coarse.ply") + " -s -q --memory-limit 32M";
  ASSERT_EQ(run_metro(args, "METRO_TEST_FREE_BYTES=1000").code, 3);
  // (mpirun's two programs: rank 0 as usual, rank 1 with a disk of 1000 bytes.)
  const RunResult r =
      run_metro(args, mpirun(1) + " " + METRO_EXE + " " + args + " : -np 1 -x METRO_TEST_FREE_BYTES=1000");
  EXPECT_EQ(r.code, 3) << r.err;
  EXPECT_TRUE(std::regex_match(r.err, std::regex("metro: error: rank 1 of 2: [^\n]+GB free[^\n]+\n"))) << r.err;
  EXPECT_EQ(r.out, "");
}

// What the ranks cannot do is refused before any work, in one line, exit 1: the visual
// outputs without a run file (they come from one, which the ranks make with -o), and a
// mesh on standard input.
TEST(Distributed, WhatNeedsOneProcessIsRefusedWithOneLine) {
  Scratch s;
  generate(s, 4000, 500);
  const std::string meshes = s.path("scan.ply") + " " + s.path("coarse.ply");
  for (const std::string& options : {"--html " + s.path("r.html"), "--color " + s.path("c.ply"), std::string("-b")}) {
    const RunResult r = run_ranks(2, meshes + " " + options);
    EXPECT_EQ(r.code, 1) << options << ": " << r.err;
    EXPECT_TRUE(std::regex_match(r.err, std::regex("metro: error: [^\n]+ under mpirun [^\n]+-o RUN.h5[^\n]+\n")))
        << options << ": " << r.err;
  }
  EXPECT_FALSE(metro::file_exists(s.path("r.html")));
  const RunResult in = run_ranks(2, "- " + s.path("coarse.ply") + " < " + s.path("scan.ply"));
  EXPECT_EQ(in.code, 1) << in.err;
  EXPECT_TRUE(std::regex_match(in.err, std::regex("metro: error: [^\n]+standard input[^\n]+\n"))) << in.err;
  // stats runs on rank 0 alone: one report.
  const RunResult stats = run_ranks(3, "stats " + s.path("coarse.ply") + " --json -");
  EXPECT_EQ(stats.code, 0) << stats.err;
  EXPECT_EQ(stats.out, run_metro("stats " + s.path("coarse.ply") + " --json -").out);
}

// Every group, attribute and dataset of two run files, compared bit for bit
// (scripts/run_file_diff.py, h5py): the differences' paths, "" when there are none.
std::string run_file_differences(const std::string& a, const std::string& b) {
  const RunResult r = run_command(std::string(METRO_PYTHON) + " " + METRO_SOURCE_DIR + "/scripts/run_file_diff.py " + a + " " + b);
  if (r.code == 0 || r.code == 1) return r.out.substr(0, r.out.find('\n'));
  return "(run_file_diff.py failed: " + r.err + ")";
}

// The pieces of a side's plan in a report's timing (`timing.SIDE.chunks`).
int side_chunks(const std::string& json, const std::string& side) {
  std::smatch m;
  const std::regex chunks("\"" + side + "\": \\{\\s*\"seconds\"[^}]*?\"chunks\": ([0-9]+)");
  return std::regex_search(json, m, chunks) ? std::stoi(m[1].str()) : -1;
}

// The settled chunks of every rank in a report's timing, added.
int settled_chunks(const std::string& json) {
  const std::regex chunks("\"chunks\": ([0-9]+),\\s*\"bytes_sent\"");
  int n = 0;
  for (std::sregex_iterator m(json.begin(), json.end(), chunks), end; m != end; ++m) n += std::stoi((*m)[1].str());
  return n;
}

// With -o, the ranks' parts joined by rank 0 (docs/distributed.md, "The run file"): every
// dataset and attribute of the run file is one process's, bit for bit, with 1 to 4 ranks,
// in memory and with bricks, for scan conversion and -r, with samples counted apart and
// with feature edges; so is the report, and so are the visual outputs made from it.
TEST(Distributed, TheRunFileIsOneProcesssWithOneToFourRanks) {
  Scratch s;
  generate(s, 60000, 3000);
  const std::string meshes = s.path("scan.ply") + " " + s.path("coarse.ply");
  const std::string run = " -o " + s.path("run.h5") + " --json " + s.path("report.json") + " -q";
  for (const char* options : {"-s --memory-limit 32M --color " , "-s -r --memory-limit 32M --max-distance 0.05% --ignore-boundary",
                              "-s --feature-edges --verify 100"}) {
    std::string o = options;
    if (o.find("--color") != std::string::npos) o += s.path("colors.ply");
    ASSERT_EQ(run_metro(meshes + " " + o + run).code, 0) << o;
    std::rename(s.path("run.h5").c_str(), s.path("alone.h5").c_str());
    const std::string alone = read_file(s.path("report.json"));
    const std::string colors = o.find("--color") != std::string::npos ? read_file(s.path("colors.ply")) : "";
    for (int ranks = 1; ranks <= 4; ++ranks) {
      // (Each output removed first: one that the ranks did not write cannot pass.)
      for (const char* f : {"run.h5", "report.json", "colors.ply"}) std::remove(s.path(f).c_str());
      const RunResult r = run_ranks(ranks, meshes + " " + o + run);
      ASSERT_EQ(r.code, 0) << o << ", " << ranks << " ranks: " << r.err;
      EXPECT_EQ(run_file_differences(s.path("alone.h5"), s.path("run.h5")), "") << o << ", " << ranks << " ranks";
      EXPECT_EQ(without_timing(read_file(s.path("report.json"))), without_timing(alone)) << o << ", " << ranks << " ranks";
      if (!colors.empty()) {
        EXPECT_EQ(read_file(s.path("colors.ply")), colors) << ranks << " ranks";
      }
      // Every part joined and removed with the run's directory.
      EXPECT_FALSE(metro::file_exists(s.path("run.h5.tmp"))) << o << ", " << ranks << " ranks";
    }
  }
}

// A job interrupted on every rank (the test hook signals each rank on its third progress
// update of a phase, not on the clock: in the sides' sampling, and in rank 0's join of the
// backward side, 31 chunks) and resumed: with the same ranks it takes the
// pieces that their parts hold and settles only the rest; with other ranks, or alone, it
// computes again what the run file lacks. Every time the run file and the report are those
// of a run never interrupted.
TEST(Distributed, AJobKilledOnEveryRankResumesToTheSameBits) {
  Scratch s;
  generate(s, 60000, 3000);
  const std::string args = s.path("scan.ply") + " " + s.path("coarse.ply") + " -s --memory-limit 32M -o " +
                           s.path("run.h5");
  // (The run file keeps the command line of the run that made it: the interrupted one's.)
  const std::string json = " --json " + s.path("report.json") + " -q --progress lines";
  ASSERT_EQ(run_metro(args + json).code, 0);
  std::rename(s.path("run.h5").c_str(), s.path("whole.h5").c_str());
  const std::string whole = read_file(s.path("report.json"));
  const RunResult full = run_ranks(2, args + json);
  ASSERT_EQ(full.code, 0) << full.err;
  const int all_pieces = settled_chunks(read_file(s.path("report.json")));
  ASSERT_GT(all_pieces, 8);
  // The backward side's pieces on 3 ranks, for the resume on 3 after the join's cut.
  ASSERT_EQ(run_ranks(3, args + json).code, 0);
  const int backward_pieces_3 = side_chunks(read_file(s.path("report.json")), "backward");
  ASSERT_GT(backward_pieces_3, 0);
  for (const char* phase : {"forward: sampling", "backward: sampling", "backward: joining the ranks' parts"}) {
    for (int again : {2, 3, 1}) {
      std::remove(s.path("run.h5").c_str());
      const RunResult cut = run_ranks(2, args + json, std::string("-x METRO_TEST_SIGNAL=\"INT 3 ") + phase + "\"");
      ASSERT_EQ(cut.code, 130) << phase << ": " << cut.err;
      ASSERT_TRUE(metro::file_exists(s.path("run.h5.tmp/rank-1-of-2/part.h5"))) << phase;
      std::remove(s.path("report.json").c_str());  // (the resume's own, below)
      const RunResult r = again == 1 ? run_metro(args + " --resume" + json) : run_ranks(again, args + " --resume" + json);
      ASSERT_EQ(r.code, 0) << phase << ", resumed on " << again << ": " << r.err;
      const std::string report = read_file(s.path("report.json"));
      EXPECT_EQ(run_file_differences(s.path("whole.h5"), s.path("run.h5")), "") << phase << ", resumed on " << again;
      EXPECT_EQ(without_timing(report), without_timing(whole)) << phase << ", resumed on " << again;
      if (again == 2) {
        EXPECT_LT(settled_chunks(report), all_pieces) << phase << ": the parts' pieces were settled again";
      }
      if (again == 3 && std::string(phase) == "backward: joining the ranks' parts") {
        // Fresh parts (another N): the chunks the run file had joined are left out.
        EXPECT_LT(settled_chunks(report), backward_pieces_3) << "the joined chunks were settled again";
      }
      EXPECT_FALSE(metro::file_exists(s.path("run.h5.tmp"))) << phase << ", resumed on " << again;
    }
  }
  // A run started alone and cut in its forward sampling, resumed on 2 ranks: they share
  // the chunks the lone process had not committed, rank 0 adding the committed ones' sums.
  std::remove(s.path("run.h5").c_str());
  const RunResult alone = run_metro(args + json, "METRO_TEST_SIGNAL='INT 3 forward: sampling'");
  ASSERT_EQ(alone.code, 130) << alone.err;
  std::remove(s.path("report.json").c_str());
  const RunResult r = run_ranks(2, args + " --resume" + json);
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string report = read_file(s.path("report.json"));
  EXPECT_EQ(run_file_differences(s.path("whole.h5"), s.path("run.h5")), "") << "started alone, resumed on 2";
  EXPECT_EQ(without_timing(report), without_timing(whole)) << "started alone, resumed on 2";
  EXPECT_LT(settled_chunks(report), all_pieces) << "the chunks committed alone were settled again";
}

// Interrupted in the forward sampling (the test hook signals on the third progress update,
// not on the clock): every rank stops, one line says so, exit 130.
TEST(Distributed, AnInterruptedRunStopsEveryRank) {
  Scratch s;
  generate(s, 60000, 3000);
  const RunResult r =
      run_ranks(2, s.path("scan.ply") + " " + s.path("coarse.ply") + " -s --memory-limit 32M --progress lines",
                "-x METRO_TEST_SIGNAL='INT 3 forward: sampling'");
  EXPECT_EQ(r.code, 130) << r.err;
  // Rank 0's line (or, were rank 0 stalled for 10 s, rank 1's own), once.
  EXPECT_TRUE(std::regex_search(r.err, std::regex("(^|\n)metro: interrupted( \\(rank 1 of 2\\))?\n"))) << r.err;
  EXPECT_EQ(r.err.find("interrupted"), r.err.rfind("interrupted")) << r.err;
  EXPECT_EQ(r.out, "");
}

}  // namespace
