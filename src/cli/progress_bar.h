#pragma once
// The terminal progress bar: phase, percent, rate and time left, redrawn at most ten
// times a second on stderr, and only when stderr is a terminal. In lines mode (--progress
// lines) it is instead a line on stderr at each phase's start and at each tenth of it,
// with the elapsed time and the time left, whatever stderr is: for batch logs. With the environment
// variable METRO_PROGRESS_LOG set, each phase is also logged as a line with the elapsed
// time and the resident set size, whatever stderr is (docs/cli.md).
//
// A test hook: with METRO_TEST_SIGNAL="SIGNAL N PHASE" (SIGNAL KILL, INT or TERM; PHASE the
// rest, a part of a phase's name such as "forward: sampling"), the process sends itself
// SIGNAL at the N-th progress update of a phase whose name contains PHASE: tests interrupt
// a run at a point of its progress, never after a delay.

#include <chrono>
#include <cstdint>
#include <string>

#include "metro/core/control.h"

namespace metro::cli {

class ProgressBar final : public Progress {
public:
  // enabled: the user did not ask --no-progress; the bar still stays silent unless
  // stderr is a terminal.
  explicit ProgressBar(bool enabled, bool lines = false);
  ~ProgressBar() override;
  void begin(const std::string& phase, std::uint64_t total, const char* unit) override;
  void update(std::uint64_t done) override;
  void end() override;
  bool active() const { return active_; }

private:
  void draw(bool final);
  void line(const char* what) const;
  double rate() const;                    // of the phase so far, units a second
  double left_seconds(double rate) const;  // of the phase, at that rate
  bool active_;
  bool lines_;   // --progress lines
  int tenths_ = 0;  // of the phase, already printed (lines)
  bool log_;  // METRO_PROGRESS_LOG: a line per phase with time and resident set (any stderr)
  std::chrono::steady_clock::time_point origin_;
  std::string phase_;
  const char* unit_ = "";
  std::uint64_t total_ = 0, done_ = 0;
  std::chrono::steady_clock::time_point start_, last_;
  bool drawn_ = false;
  // METRO_TEST_SIGNAL
  int test_signal_ = 0;
  std::string test_phase_;
  std::uint64_t test_count_ = 0, test_updates_ = 0;
};

}  // namespace metro::cli
