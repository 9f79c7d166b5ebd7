// Shared by the libFuzzer harnesses: a parser may answer any input with coamd::Error; anything
// else that escapes (another exception, a crash, a sanitizer report, a leak) is a bug.
#pragma once

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "runtime/error.h"

namespace coamd::fuzz {

inline std::string bytes_of(const uint8_t* data, size_t size) {
  return std::string(reinterpret_cast<const char*>(data), size);
}

// Runs `parse`; a coamd::Error is a valid answer and returns false.
template <class F>
bool accepts(F&& parse) {
  try {
    parse();
    return true;
  } catch (const Error&) {
    return false;
  }
}

// Checks an invariant of an accepted input; a broken one aborts, which libFuzzer reports.
inline void check(bool condition, const char* what) {
  if (!condition) {
    std::fprintf(stderr, "fuzz invariant broken: %s\n", what);
    std::abort();
  }
}

// A per-process scratch file holding `bytes`, for the readers that take a path (in /dev/shm
// when it exists, so the runs do not wear the disk). Everything under its prefix is removed at exit.
inline std::string scratch_file(const std::string& bytes, const std::string& suffix) {
  static const std::string dir = access("/dev/shm", W_OK) == 0 ? "/dev/shm" : "/tmp";
  static const std::string prefix = [] {
    std::atexit([] {
      std::error_code ignored;
      for (const auto& e : std::filesystem::directory_iterator(dir, ignored))
        if (e.path().filename().string().rfind("coamd-fuzz-" + std::to_string(getpid()), 0) == 0)
          std::filesystem::remove_all(e.path(), ignored);
    });
    return dir + "/coamd-fuzz-" + std::to_string(getpid());
  }();
  const std::string path = prefix + suffix;
  std::ofstream(path, std::ios::binary | std::ios::trunc).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  return path;
}

}  // namespace coamd::fuzz
