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
#include "metro/core/error.h"

namespace {

std::atomic<bool> g_cancel{false};

extern "C" void on_signal(int) {
  if (g_cancel.exchange(true)) {
    // A second signal: the user means it.
    const char msg[] = "\nmetro: interrupted again, exiting without saving\n";
    ssize_t r = ::write(STDERR_FILENO, msg, sizeof msg - 1);
    (void)r;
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
int fail(int code, const std::string& message, const metro::cli::Context& ctx) {
  std::fflush(stdout);
  std::fprintf(stderr, "metro: error: %s\n", metro::cli::name_stdin(message, ctx.stdin_copy).c_str());
  return code;
}

}  // namespace

int main(int argc, char** argv) {
  release_loader_pages();
  install_handlers();
  std::vector<std::string> args(argv + 1, argv + argc);
  metro::cli::Context ctx{&g_cancel, "", ""};
  try {
    if (!args.empty() && args[0] == "stats") return metro::cli::run_stats({args.begin() + 1, args.end()}, ctx);
    if (!args.empty() && args[0] == "query") return metro::cli::run_query({args.begin() + 1, args.end()}, ctx);
    if (!args.empty() && args[0] == "compare") args.erase(args.begin());
    if (args.empty()) {
      std::fputs(metro::cli::compare_help().c_str(), stderr);
      return 1;
    }
    return metro::cli::run_compare(args, ctx);
  } catch (const metro::cli::Exit& e) {
    std::fputs(e.text.c_str(), stdout);
    return 0;
  } catch (const metro::UsageError& e) {
    return fail(1, e.what(), ctx);
  } catch (const metro::ParseError& e) {
    return fail(2, e.what(), ctx);
  } catch (const metro::InputError& e) {
    return fail(2, e.what(), ctx);
  } catch (const metro::IoError& e) {
    return fail(3, e.what(), ctx);
  } catch (const metro::MismatchError& e) {
    return fail(4, e.what(), ctx);
  } catch (const metro::InternalError& e) {
    return fail(5, std::string("internal error: ") + e.what(), ctx);
  } catch (const metro::Interrupted&) {
    std::fflush(stdout);
    std::fprintf(stderr, "metro: interrupted%s\n", ctx.interrupted_note.c_str());
    return 130;
  } catch (const std::bad_alloc&) {
    return fail(5, "out of memory (try a smaller --memory-limit, which bounds metro's own buffers)", ctx);
  } catch (const std::exception& e) {
    return fail(5, std::string("internal error: ") + e.what(), ctx);
  }
}
