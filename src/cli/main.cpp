// metro: the command-line front. Parses options, calls metro_core, catches exceptions once
// and maps them to SPEC.md's exit codes.

#include <sys/mman.h>

#include <csignal>
#include <cstdio>
#include <cstring>
#include <exception>
#include <fstream>
#include <iostream>
#include <new>
#include <unistd.h>

#include "cli.h"
#include "commands.h"
#include "stdin_input.h"
#include "metro/core/cluster.h"
#include "metro/core/error.h"

namespace {

std::atomic<bool> g_cancel{false};

extern "C" void on_signal(int sig) {
  // Under mpirun a SIGTERM is mpirun ending the job: a rank's abort (which said why) or
  // mpirun's own SIGINT. With no run file there, nothing is to be saved: quietly gone.
  // (The handlers are installed after Cluster::init: its rank and size are set.)
  if (sig == SIGTERM && metro::Cluster::many()) ::_exit(143);
  if (g_cancel.exchange(true)) {
    // A second signal: the user means it (or mpirun ends the job).
    const char msg[] = "\nmetro: interrupted again, exiting without saving\n";
    if (metro::Cluster::rank() == 0) {
      ssize_t r = ::write(STDERR_FILENO, msg, sizeof msg - 1);
      (void)r;
    }
    ::_exit(130);
  }
}

void install_handlers() {
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  // A file-size limit makes write() fail with EFBIG (exit 3) instead of killing us;
  // a closed pipe makes it fail with EPIPE.
  std::signal(SIGXFSZ, SIG_IGN);
  std::signal(SIGPIPE, SIG_IGN);
}

// The dynamic loader reads every library's relocation and symbol tables to start the
// program: 25 MB for libopenvdb alone, resident for the life of the process although they
// are not read again (and a page that is, is read back from the file). Those read-only
// file pages are given back, so that they do not count against --memory-limit's budget.
void release_loader_pages() {
  std::FILE* maps = std::fopen("/proc/self/maps", "r");
  if (!maps) return;
  char line[4096];
  while (std::fgets(line, sizeof line, maps)) {
    unsigned long lo = 0, hi = 0;
    char perms[5] = {0};
    int name_at = 0;
    if (std::sscanf(line, "%lx-%lx %4s %*s %*s %*s %n", &lo, &hi, perms, &name_at) < 3) continue;
    const char* name = line + name_at;
    // Read-only, private, file-backed library segments of a megabyte or more.
    if (std::strcmp(perms, "r--p") != 0 || hi - lo < (1ul << 20) || !std::strstr(name, ".so")) continue;
    ::madvise(reinterpret_cast<void*>(lo), hi - lo, MADV_DONTNEED);
  }
  std::fclose(maps);
}

// The one error line; a copy of standard input is named "-" (Context::stdin_copy).
// Under mpirun (docs/distributed.md) every rank reads the same files with the same options,
// so that an error of the input or of the command line (`shared`) is met by all of them:
// rank 0 alone says it. An error of one rank's own (its disk, its memory) is said by that
// rank, which names itself.
bool g_shared_error = false;
std::string g_held;  // a shared error's line, held back by a rank other than 0

int fail(int code, const std::string& message, const metro::cli::Context& ctx, bool shared = false) {
  std::fflush(stdout);
  g_shared_error = shared;
  const int rank = metro::Cluster::rank();
  const std::string line = rank == 0 ? "metro: error: " + metro::cli::name_stdin(message, ctx.stdin_copy)
                                     : "metro: error: rank " + std::to_string(rank) + " of " +
                                           std::to_string(metro::Cluster::size()) + ": " + message;
  if (rank == 0 || !shared) std::fprintf(stderr, "%s\n", line.c_str());
  else g_held = line;
  return code;
}

int run(int argc, char** argv, metro::cli::Context& ctx) {
  std::vector<std::string> args(argv + 1, argv + argc);
  try {
    // stats and query on rank 0 alone (docs/distributed.md); the others end at once.
    if (metro::Cluster::rank() != 0 && !args.empty() && (args[0] == "stats" || args[0] == "query")) return 0;
    if (!args.empty() && args[0] == "stats") return metro::cli::run_stats({args.begin() + 1, args.end()}, ctx);
    if (!args.empty() && args[0] == "query") return metro::cli::run_query({args.begin() + 1, args.end()}, ctx);
    if (!args.empty() && args[0] == "compare") args.erase(args.begin());
    if (args.empty()) {
      if (metro::Cluster::rank() == 0) std::fputs(metro::cli::compare_help().c_str(), stderr);
      g_shared_error = true;
      g_held = "metro: error: no meshes given";
      return 1;
    }
    return metro::cli::run_compare(args, ctx);
  } catch (const metro::cli::Exit& e) {
    std::fputs(e.text.c_str(), stdout);
    return 0;
  } catch (const metro::UsageError& e) {
    return fail(1, e.what(), ctx, true);
  } catch (const metro::ParseError& e) {
    return fail(2, e.what(), ctx, true);
  } catch (const metro::InputError& e) {
    return fail(2, e.what(), ctx, true);
  } catch (const metro::IoError& e) {
    return fail(3, e.what(), ctx);
  } catch (const metro::MismatchError& e) {
    return fail(4, e.what(), ctx);
  } catch (const metro::InternalError& e) {
    return fail(5, std::string("internal error: ") + e.what(), ctx);
  } catch (const metro::Interrupted&) {
    std::fflush(stdout);
    if (metro::Cluster::rank() == 0) std::fprintf(stderr, "metro: interrupted%s\n", ctx.interrupted_note.c_str());
    g_shared_error = true;  // (mpirun signals every rank)
    g_held = "metro: interrupted (rank " + std::to_string(metro::Cluster::rank()) + " of " +
             std::to_string(metro::Cluster::size()) + ")";
    return 130;
  } catch (const std::bad_alloc&) {
    return fail(5, "out of memory (try a smaller --memory-limit, which bounds metro's own buffers)", ctx);
  } catch (const std::exception& e) {
    return fail(5, std::string("internal error: ") + e.what(), ctx);
  }
}

}  // namespace

int main(int argc, char** argv) {
  release_loader_pages();
  metro::Cluster::init(&argc, &argv);
  install_handlers();
  metro::cli::Context ctx{&g_cancel, "", ""};
  if (metro::Cluster::rank() != 0) std::freopen("/dev/null", "w", stdout);  // one report, rank 0's
  const int code = run(argc, argv, ctx);
  if (metro::Cluster::many() && code != 0) {
    // The other ranks may be waiting for this one in a collective. Rank 0 ends them all
    // with its code, and so does another rank for an error of its own. An error that
    // every rank meets (the input's, the command line's, a signal from mpirun) rank 0
    // reports: another rank gives it the time to, and ends the job itself, saying its
    // held line, only if rank 0 did not (then the error was this rank's alone: a signal
    // sent to it only).
    // (mpirun's signals to the ranks it ends are then no news.)
    std::signal(SIGINT, SIG_DFL);
    std::signal(SIGTERM, SIG_DFL);
    if (metro::Cluster::rank() != 0 && g_shared_error) {
      metro::Cluster::wait_for_end(10.0);
      std::fprintf(stderr, "%s\n", g_held.c_str());
    }
    metro::Cluster::abort(code);
  }
  metro::Cluster::finalize();
  return code;
}
