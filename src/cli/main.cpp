// metro: the command-line front. Parses options, calls metro_core, catches exceptions once
// and maps them to SPEC.md's exit codes.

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
#include "metro/error.h"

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

int fail(int code, const std::string& message) {
  std::fflush(stdout);
  std::fprintf(stderr, "metro: error: %s\n", message.c_str());
  return code;
}

}  // namespace

int main(int argc, char** argv) {
  install_handlers();
  std::vector<std::string> args(argv + 1, argv + argc);
  metro::cli::Context ctx{&g_cancel, ""};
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
    return fail(1, e.what());
  } catch (const metro::ParseError& e) {
    return fail(2, e.what());
  } catch (const metro::InputError& e) {
    return fail(2, e.what());
  } catch (const metro::IoError& e) {
    return fail(3, e.what());
  } catch (const metro::MismatchError& e) {
    return fail(4, e.what());
  } catch (const metro::Interrupted&) {
    std::fflush(stdout);
    std::fprintf(stderr, "metro: interrupted%s\n", ctx.interrupted_note.c_str());
    return 130;
  } catch (const std::bad_alloc&) {
    return fail(5, "out of memory (try a smaller --memory-limit, which bounds metro's own buffers)");
  } catch (const std::exception& e) {
    return fail(5, std::string("internal error: ") + e.what());
  }
}
