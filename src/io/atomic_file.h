// Whole-file reads and crash-safe writes. A write goes to a temporary file in the destination's
// directory, is fsync'ed and then renamed over the destination, so a reader (or a crash) sees
// either the old file or the complete new one, never a half-written checkpoint.
#pragma once

#include <cstddef>
#include <functional>
#include <string>

namespace coamd::io {

// Throws Status::io_error naming the file.
std::string read_file(const std::string& path);

// A regular file read in pieces at any offset, so that a large file (a checkpoint) goes straight
// into its parsed form, never whole into one string first. Throws Status::io_error naming the
// file: when it cannot be opened or is not a regular file (read_file takes pipes), and when a
// read fails or finds the file shorter than when it was opened.
class FileReader {
 public:
  explicit FileReader(const std::string& path);
  ~FileReader();
  FileReader(const FileReader&) = delete;
  FileReader& operator=(const FileReader&) = delete;

  size_t size() const { return size_; }
  // Exactly `n` bytes from `offset` into `dst`.
  void read(size_t offset, size_t n, void* dst) const;

 private:
  std::string path_;
  int fd_ = -1;
  size_t size_ = 0;
};

// Replaces `path` with `bytes` atomically (POSIX rename within one directory); the directory is
// fsync'ed too so the rename survives a power loss. Throws Status::io_error naming the file and
// the system's reason; the previous file is then untouched and no temporary is left.
//
// Test hook: with COAMD_TEST_FAIL_WRITE="<n>:<ENOSPC|EIO>" in the environment, the n-th call
// (counted from when the variable took its value) fails half-way through writing, as a full disk
// or an I/O error would, so tests can check what a failed write leaves behind.
void write_file_atomic(const std::string& path, const std::string& bytes);

// Takes a file's bytes piece by piece, in order.
using ByteSink = std::function<void(const void* data, size_t size)>;

// write_file_atomic of the `size` bytes that `produce` passes to its sink as it makes them, so a
// large file (a checkpoint) is never held whole in memory a second time. Status::internal when
// `produce` gives other than `size` bytes; an exception from `produce` removes the temporary and
// propagates, leaving `path` as it was.
void write_file_atomic(const std::string& path, size_t size, const std::function<void(const ByteSink&)>& produce);

}  // namespace coamd::io
