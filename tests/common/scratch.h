// A per-process scratch directory for tests that write files (datasets, checkpoints, logs):
// <build>/test-scratch/<name>-<pid>, empty at first use and removed when the test program exits.
// Header-only: COAMD_BINARY_DIR is defined for each test executable.
#pragma once

#include <unistd.h>

#include <filesystem>
#include <string>
#include <system_error>

namespace coamd::test {

class ScratchDir {
 public:
  explicit ScratchDir(const std::string& name)
      : path_(std::filesystem::path(COAMD_BINARY_DIR) / "test-scratch" / (name + "-" + std::to_string(::getpid()))) {
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~ScratchDir() {
    std::error_code ignored;
    std::filesystem::remove_all(path_, ignored);
  }
  ScratchDir(const ScratchDir&) = delete;
  ScratchDir& operator=(const ScratchDir&) = delete;
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

}  // namespace coamd::test
