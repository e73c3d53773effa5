#pragma once
// How long-running library calls report progress and learn that they must stop.
// The library never prints: it calls a Progress the caller supplies (the CLI draws a bar
// on stderr when it is a terminal), and polls a cancel flag (set by the CLI's SIGINT and
// SIGTERM handler) at safe points, throwing Interrupted there.

#include <atomic>
#include <cstdint>
#include <string>

#include "metro/core/error.h"

namespace metro {

class Progress {
public:
  virtual ~Progress() = default;
  // A new phase of work measured in `unit` ("faces", "bytes", "samples"), `total` of them
  // (0 when unknown).
  virtual void begin(const std::string& phase, std::uint64_t total, const char* unit) = 0;
  // Work done so far in the current phase (absolute, not an increment).
  virtual void update(std::uint64_t done) = 0;
  virtual void end() = 0;
};

struct Control {
  Progress* progress = nullptr;
  const std::atomic<bool>* cancel = nullptr;

  void check() const {
    if (cancel && cancel->load(std::memory_order_relaxed)) throw Interrupted();
  }
  bool cancelled() const { return cancel && cancel->load(std::memory_order_relaxed); }
  void begin(const std::string& phase, std::uint64_t total, const char* unit) const {
    if (progress) progress->begin(phase, total, unit);
  }
  void update(std::uint64_t done) const {
    if (progress) progress->update(done);
  }
  void end() const {
    if (progress) progress->end();
  }
};

}  // namespace metro
