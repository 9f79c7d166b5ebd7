// Helpers for the data tests: the shared data directory (tests skip visibly without it), a
// temporary directory removed at the end of the test, and expecting a coamd::Error.
#pragma once

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <random>
#include <string>

#include "runtime/error.h"

namespace coamd::test {

inline std::string shared_dir() {
  const char* env = std::getenv("COAMD_SHARED_DIR");
  return env && *env ? env : COAMD_SHARED_DIR;
}

// The path of a shared data file, or "" when it is absent (the caller skips).
inline std::string shared_file(const std::string& relative) {
  const std::string path = shared_dir() + "/" + relative;
  return std::filesystem::exists(path) ? path : std::string();
}

#define COAMD_REQUIRE_SHARED(var, relative)                                                   \
  const std::string var = ::coamd::test::shared_file(relative);                               \
  if (var.empty()) GTEST_SKIP() << "shared data '" << relative << "' not found under "        \
                                << ::coamd::test::shared_dir() << " (set COAMD_SHARED_DIR)"

class TempDir {
 public:
  TempDir() {
    std::random_device rd;
    path_ = (std::filesystem::temp_directory_path() / ("coamd-data-" + std::to_string(rd()) + std::to_string(rd())))
                .string();
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ignored;
    std::filesystem::remove_all(path_, ignored);
  }
  const std::string& path() const { return path_; }
  std::string operator/(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

// Runs f, expects a coamd::Error of the given status whose message contains every fragment.
template <class F>
void expect_error(F&& f, Status status, std::initializer_list<std::string> fragments) {
  try {
    f();
  } catch (const Error& e) {
    EXPECT_EQ(e.status(), status) << e.what();
    for (const auto& fragment : fragments)
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos)
          << "message '" << e.what() << "' lacks '" << fragment << "'";
    return;
  }
  ADD_FAILURE() << "expected a coamd::Error with status " << status_name(status);
}

}  // namespace coamd::test
