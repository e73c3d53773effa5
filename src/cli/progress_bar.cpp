#include "progress_bar.h"

#include <unistd.h>

#include <algorithm>
#include <csignal>
#include <sstream>

#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "metro/core/temp_dir.h"

namespace metro::cli {

namespace {
std::string human(double v) {
  char b[32];
  if (v >= 1e9) std::snprintf(b, sizeof b, "%.1fG", v / 1e9);
  else if (v >= 1e6) std::snprintf(b, sizeof b, "%.1fM", v / 1e6);
  else if (v >= 1e3) std::snprintf(b, sizeof b, "%.1fk", v / 1e3);
  else std::snprintf(b, sizeof b, "%.0f", v);
  return b;
}
std::string clock_text(double s) {
  char b[32];
  int t = static_cast<int>(s + 0.5);
  if (t >= 3600) std::snprintf(b, sizeof b, "%dh%02dm", t / 3600, t / 60 % 60);
  else std::snprintf(b, sizeof b, "%dm%02ds", t / 60, t % 60);
  return b;
}
}  // namespace

namespace {
// The resident set now, from /proc (for METRO_PROGRESS_LOG).
long rss_mb() {
  long pages = 0, resident = 0;
  if (std::FILE* f = std::fopen("/proc/self/statm", "r")) {
    if (std::fscanf(f, "%ld %ld", &pages, &resident) != 2) resident = 0;
    std::fclose(f);
  }
  return resident * (sysconf(_SC_PAGESIZE) / 1024) / 1024;
}
}  // namespace

ProgressBar::ProgressBar(bool enabled, bool lines)
    : active_(enabled && !lines && ::isatty(STDERR_FILENO)),
      lines_(enabled && lines),
      log_(std::getenv("METRO_PROGRESS_LOG") != nullptr) {
  origin_ = std::chrono::steady_clock::now();
  if (const char* hook = std::getenv("METRO_TEST_SIGNAL")) {
    std::istringstream in(hook);
    std::string sig;
    in >> sig >> test_count_;
    std::getline(in >> std::ws, test_phase_);
    test_signal_ = sig == "KILL" ? SIGKILL : sig == "INT" ? SIGINT : sig == "TERM" ? SIGTERM : sig == "STOP" ? SIGSTOP : 0;
    if (test_count_ == 0 || test_phase_.empty()) test_signal_ = 0;
  }
}

ProgressBar::~ProgressBar() {
  if (drawn_) std::fputs("\r\033[K", stderr);
}

void ProgressBar::begin(const std::string& phase, std::uint64_t total, const char* unit) {
  if (log_) {
    // A line per phase, with the time, the resident set and the temporary files (now and
    // their peak so far): for tracing long runs.
    const double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - origin_).count();
    std::fprintf(stderr, "[%8.2f s, %5ld MB, scratch %6.0f / %6.0f MB] %s\n", t, rss_mb(),
                 static_cast<double>(scratch_bytes()) / 1e6, static_cast<double>(scratch_peak_bytes()) / 1e6, phase.c_str());
  }
  phase_ = phase;
  total_ = total;
  unit_ = unit;
  done_ = 0;
  tenths_ = 0;
  start_ = last_ = std::chrono::steady_clock::now();
  if (lines_) line(nullptr);
}

// A line of the lines mode: "metro: [  12.3 s] PHASE" at the start, then
// "metro: [  14.0 s] PHASE: 30% (1.2M faces), 4.1 s left".
void ProgressBar::line(const char* what) const {
  const auto now = std::chrono::steady_clock::now();
  const double t = std::chrono::duration<double>(now - origin_).count();
  std::string text = phase_;
  if (what) text += std::string(": ") + what;
  std::fprintf(stderr, "metro: [%7.1f s] %s\n", t, text.c_str());
  std::fflush(stderr);
}

void ProgressBar::update(std::uint64_t done) {
  done_ = done;
  if (test_signal_ && phase_.find(test_phase_) != std::string::npos && ++test_updates_ == test_count_) std::raise(test_signal_);
  if (lines_ && total_ > 0) {
    const int tenths = static_cast<int>(std::min<std::uint64_t>(10, 10 * std::min(done_, total_) / total_));
    if (tenths > tenths_ && tenths < 10) {
      tenths_ = tenths;
      const std::string what = std::to_string(10 * tenths) + "% (" + human(static_cast<double>(done_)) + " " + unit_ +
                               "), " + clock_text(left_seconds(rate())) + " left";
      line(what.c_str());
    }
  }
  if (!active_) return;
  auto now = std::chrono::steady_clock::now();
  if (now - last_ < std::chrono::milliseconds(100)) return;
  last_ = now;
  draw(false);
}

double ProgressBar::rate() const {
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  return secs > 0 ? static_cast<double>(done_) / secs : 0;
}

double ProgressBar::left_seconds(double rate) const {
  return rate > 0 ? static_cast<double>(total_ - std::min(done_, total_)) / rate : 0;
}

void ProgressBar::end() {
  if (drawn_) {
    std::fputs("\r\033[K", stderr);
    std::fflush(stderr);
    drawn_ = false;
  }
}

void ProgressBar::draw(bool) {
  if (std::chrono::steady_clock::now() - start_ < std::chrono::milliseconds(500)) return;  // quick phases leave no trace
  const double rate = this->rate();
  std::string phase = phase_.size() > 40 ? "..." + phase_.substr(phase_.size() - 37) : phase_;
  char line[256];
  if (total_ > 0) {
    double f = std::min(1.0, static_cast<double>(done_) / static_cast<double>(total_));
    int w = 24, fill = static_cast<int>(f * w);
    std::string bar(static_cast<std::size_t>(fill), '#');
    bar.resize(static_cast<std::size_t>(w), '.');
    std::snprintf(line, sizeof line, "\r%s [%s] %3.0f%% %s %s/s, %s left\033[K", phase.c_str(), bar.c_str(), 100 * f,
                  human(static_cast<double>(done_)).c_str(), (human(rate) + " " + unit_).c_str(),
                  clock_text(left_seconds(rate)).c_str());
  } else {
    std::snprintf(line, sizeof line, "\r%s %s %s, %s/s\033[K", phase.c_str(), human(static_cast<double>(done_)).c_str(),
                  unit_, human(rate).c_str());
  }
  std::fputs(line, stderr);
  std::fflush(stderr);
  drawn_ = true;
}

}  // namespace metro::cli
