// The processes of one run (cluster.h): MPI when built with it and started by mpirun.

#include "metro/core/cluster.h"

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <thread>

#include "metro/core/error.h"

#ifdef METRO_HAVE_MPI
// MPI's C API only: no C++ bindings to link (libmpi_cxx).
#define OMPI_SKIP_MPICXX 1
#define MPICH_SKIP_MPICXX 1
#include <mpi.h>
#endif

namespace metro {

namespace {

int g_rank = 0, g_size = 1, g_local = 1;
bool g_mpi = false;
std::uint64_t g_sent = 0, g_received = 0;
std::uint64_t g_sent_by[static_cast<int>(Exchange::kinds)] = {}, g_received_by[static_cast<int>(Exchange::kinds)] = {};

// The size mpirun gave this process's job, from the launcher's environment (Open MPI's,
// or PMIx's, MPICH's and Slurm's PMI): 0 when no launcher started it.
int launcher_size() {
  for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_SIZE"})
    if (const char* s = std::getenv(v)) return std::atoi(s);
  return 0;
}

}  // namespace

void Cluster::init(int* argc, char*** argv) {
#ifdef METRO_HAVE_MPI
  if (launcher_size() < 2) return;  // a cluster of one: no MPI at all
  int provided = 0;
  // Only the main thread calls MPI (the sides' collectives come after their parallel loops).
  if (MPI_Init_thread(argc, argv, MPI_THREAD_FUNNELED, &provided) != MPI_SUCCESS) {
    std::fprintf(stderr, "metro: error: MPI_Init_thread failed\n");
    std::exit(5);
  }
  g_mpi = true;
  MPI_Comm_rank(MPI_COMM_WORLD, &g_rank);
  MPI_Comm_size(MPI_COMM_WORLD, &g_size);
  MPI_Comm local;
  MPI_Comm_split_type(MPI_COMM_WORLD, MPI_COMM_TYPE_SHARED, 0, MPI_INFO_NULL, &local);
  MPI_Comm_size(local, &g_local);
  MPI_Comm_free(&local);
#else
  (void)argc;
  (void)argv;
  if (launcher_size() > 1) {
    std::fprintf(stderr, "metro: error: this metro was built without MPI, and mpirun started %d of it: run it alone, "
                         "or build it with Open MPI installed (scripts/install-deps.sh)\n", launcher_size());
    std::exit(1);
  }
#endif
}

void Cluster::finalize() {
#ifdef METRO_HAVE_MPI
  if (g_mpi) MPI_Finalize();
  g_mpi = false;
#endif
}

int Cluster::rank() { return g_rank; }
int Cluster::size() { return g_size; }
int Cluster::local_size() { return g_local; }
std::uint64_t Cluster::bytes_sent() { return g_sent; }
std::uint64_t Cluster::bytes_received() { return g_received; }
std::uint64_t Cluster::bytes_sent(Exchange what) { return g_sent_by[static_cast<int>(what)]; }
std::uint64_t Cluster::bytes_received(Exchange what) { return g_received_by[static_cast<int>(what)]; }

std::vector<std::string> Cluster::allgather(const std::string& mine, Exchange what) {
#ifdef METRO_HAVE_MPI
  if (g_mpi) {
    if (mine.size() > static_cast<std::size_t>(std::numeric_limits<int>::max()))
      throw InternalError("a rank's message of " + std::to_string(mine.size()) + " bytes is too large for MPI");
    const int n = static_cast<int>(mine.size());
    std::vector<int> sizes(static_cast<std::size_t>(g_size)), at(static_cast<std::size_t>(g_size));
    MPI_Allgather(&n, 1, MPI_INT, sizes.data(), 1, MPI_INT, MPI_COMM_WORLD);
    std::size_t total = 0;
    for (int r = 0; r < g_size; ++r) {
      if (total > static_cast<std::size_t>(std::numeric_limits<int>::max()))
        throw InternalError("the ranks' messages are too large for MPI");
      at[static_cast<std::size_t>(r)] = static_cast<int>(total);
      total += static_cast<std::size_t>(sizes[static_cast<std::size_t>(r)]);
    }
    std::string all(total, '\0');
    MPI_Allgatherv(mine.data(), n, MPI_BYTE, &all[0], sizes.data(), at.data(), MPI_BYTE, MPI_COMM_WORLD);
    const std::uint64_t sent = static_cast<std::uint64_t>(n) * static_cast<std::uint64_t>(g_size - 1),
                        received = total - mine.size();
    g_sent += sent;
    g_received += received;
    g_sent_by[static_cast<int>(what)] += sent;
    g_received_by[static_cast<int>(what)] += received;
    std::vector<std::string> out(static_cast<std::size_t>(g_size));
    for (int r = 0; r < g_size; ++r)
      out[static_cast<std::size_t>(r)] = all.substr(static_cast<std::size_t>(at[static_cast<std::size_t>(r)]),
                                                     static_cast<std::size_t>(sizes[static_cast<std::size_t>(r)]));
    return out;
  }
#endif
  return {mine};
}

bool Cluster::any(bool mine) {
#ifdef METRO_HAVE_MPI
  if (g_mpi) {
    int in = mine ? 1 : 0, out = 0;
    MPI_Allreduce(&in, &out, 1, MPI_INT, MPI_LOR, MPI_COMM_WORLD);
    return out != 0;
  }
#endif
  return mine;
}

void Cluster::abort(int code) {
  std::fflush(stdout);
  std::fflush(stderr);
#ifdef METRO_HAVE_MPI
  if (g_mpi) MPI_Abort(MPI_COMM_WORLD, code);
#endif
  std::exit(code);
}

void Cluster::wait_for_end(double seconds) {
  if (!g_mpi) return;
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < until) std::this_thread::sleep_for(std::chrono::milliseconds(20));
}

}  // namespace metro
