#pragma once
// The processes of one run (docs/distributed.md): under `mpirun -np N metro ...` the N
// ranks of MPI_COMM_WORLD, else one. A build without MPI, or a process that mpirun did not
// start, is a cluster of one, and every function here is then a no-op or the identity, so
// that the rest of metro calls them unconditionally.
//
// MPI is started only when the environment says that mpirun (or another PMIx launcher)
// started the process: a plain `metro a.ply b.ply` never pays MPI's start-up (half a second
// here), nor needs a working MPI installation.

#include <cstdint>
#include <string>
#include <vector>

namespace metro {

// What an exchange is for, to count its bytes apart (docs/distributed.md): the sides'
// exact sums and bound states, the vertices' maxima, the percentiles' passes, and the
// rest (the ranks' own figures).
enum class Exchange : int { sums = 0, vertices, percentiles, other, kinds };

class Cluster {
public:
  // From main, first: MPI_Init_thread when launched by mpirun with more than one process.
  static void init(int* argc, char*** argv);
  // At a normal exit (after init).
  static void finalize();

  static int rank();
  static int size();
  static bool many() { return size() > 1; }
  // Processes of this run on this machine (mpirun's local size), for the default threads.
  static int local_size();

  // Collective: every rank's bytes, in rank order (rank r's at [r]). One process: {mine}.
  static std::vector<std::string> allgather(const std::string& mine, Exchange what = Exchange::other);
  // Collective: the logical OR of every rank's flag.
  static bool any(bool mine);

  // Bytes this rank sent and received through allgather, since the start.
  static std::uint64_t bytes_sent();
  static std::uint64_t bytes_received();
  // The same for one kind of exchange.
  static std::uint64_t bytes_sent(Exchange what);
  static std::uint64_t bytes_received(Exchange what);

  // Ends every rank with exit code `code` (MPI_Abort), for an error only this rank met
  // while the others may wait for it in a collective. One process: std::exit(code).
  [[noreturn]] static void abort(int code);
  // Waits for mpirun to end the job (rank 0's abort), at most `seconds`: for a rank whose
  // error every rank met and rank 0 reports. Returns if the job did not end by then. One
  // process: returns at once. (No MPI call: the other ranks may be in any collective.)
  static void wait_for_end(double seconds);
};

}  // namespace metro
