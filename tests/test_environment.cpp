// The test process's temporary directory: one of its own, under the TMPDIR it was given
// (or /tmp), given to every test and every metro a test starts (TMPDIR), and removed
// with all it holds when the process ends. A run that a test kills on purpose (SIGKILL:
// the crash tests) cannot remove its scratch directory; it is removed here, so that the
// suite leaves nothing in /tmp.

#include <gtest/gtest.h>

#include <cstdlib>
#include <string>

#include "metro/core/temp_dir.h"

namespace {

class OwnTmpDir : public testing::Environment {
public:
  void SetUp() override {
    dir_ = std::make_unique<metro::TempDir>("", "metro-tests");
    const char* old = std::getenv("TMPDIR");
    had_ = old != nullptr;
    if (had_) old_ = old;
    setenv("TMPDIR", dir_->path().c_str(), 1);
  }
  void TearDown() override {
    if (had_) setenv("TMPDIR", old_.c_str(), 1);
    else unsetenv("TMPDIR");
    dir_.reset();  // (removes the tree)
  }

private:
  std::unique_ptr<metro::TempDir> dir_;
  bool had_ = false;
  std::string old_;
};

const testing::Environment* const kOwnTmpDir = testing::AddGlobalTestEnvironment(new OwnTmpDir);

}  // namespace
