#include "io/atomic_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <mutex>
#include <random>
#include <sstream>

#include "runtime/error.h"

namespace coamd::io {
namespace {

[[noreturn]] void io_fail(const std::string& what, const std::string& path) {
  fail(Status::io_error, what + " '" + path + "': " + std::strerror(errno));
}

std::string directory_of(const std::string& path) {
  const auto slash = path.find_last_of('/');
  if (slash == std::string::npos) return ".";
  return slash == 0 ? "/" : path.substr(0, slash);
}

// Unique per process and call, so concurrent writers of one path never share a temporary. The
// device is shared by every thread (the C API writes from several), so one draws at a time.
std::string temporary_name(const std::string& path) {
  static std::mutex mutex;
  static std::random_device device;
  unsigned draw = 0;
  {
    std::lock_guard<std::mutex> lock(mutex);
    draw = device();
  }
  std::ostringstream name;
  name << path << ".tmp." << ::getpid() << "." << std::hex << draw;
  return name.str();
}

// The errno the COAMD_TEST_FAIL_WRITE hook injects into this call, or 0.
int injected_write_error() {
  const char* spec = std::getenv("COAMD_TEST_FAIL_WRITE");
  static std::mutex mutex;
  static std::string active;
  static long calls = 0;
  std::lock_guard<std::mutex> lock(mutex);
  if (spec == nullptr || *spec == '\0') {
    active.clear();
    return 0;
  }
  if (active != spec) {
    active = spec;
    calls = 0;
  }
  const std::string text(spec);
  const size_t colon = text.find(':');
  const long nth = std::atol(text.substr(0, colon).c_str());
  if (++calls != nth || colon == std::string::npos) return 0;
  const std::string name = text.substr(colon + 1);
  return name == "EIO" ? EIO : ENOSPC;
}

}  // namespace

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) io_fail("cannot open", path);
  // Read into a string of the file's size: a stringstream would hold a checkpoint twice. What a
  // size does not cover (a pipe has none, /proc reports 0, a file may grow) is read as a stream.
  in.seekg(0, std::ios::end);
  const std::streamoff size = in.tellg();
  in.seekg(0);
  std::string bytes;
  if (size > 0) {
    bytes.resize(static_cast<size_t>(size));
    in.read(bytes.data(), size);
    bytes.resize(static_cast<size_t>(in.gcount()));
  }
  if (in.bad()) io_fail("cannot read", path);
  in.clear();
  std::ostringstream rest;
  rest << in.rdbuf();
  if (in.bad()) io_fail("cannot read", path);
  bytes += rest.str();
  return bytes;
}

FileReader::FileReader(const std::string& path) : path_(path) {
  fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd_ < 0) io_fail("cannot open", path);
  struct stat info {};
  if (::fstat(fd_, &info) != 0) {
    const int saved = errno;
    ::close(fd_);
    errno = saved;
    io_fail("cannot stat", path);
  }
  if (!S_ISREG(info.st_mode)) {
    ::close(fd_);
    fail(Status::io_error, "cannot read '" + path + "' in pieces: not a regular file");
  }
  size_ = static_cast<size_t>(info.st_size);
}

FileReader::~FileReader() { ::close(fd_); }

void FileReader::read(size_t offset, size_t n, void* dst) const {
  char* out = static_cast<char*>(dst);
  for (size_t done = 0; done < n;) {
    const ssize_t got = ::pread(fd_, out + done, n - done, static_cast<off_t>(offset + done));
    if (got < 0 && errno == EINTR) continue;
    if (got < 0) io_fail("cannot read", path_);
    if (got == 0)
      fail(Status::io_error, "cannot read '" + path_ + "': it ends at byte " +
                                 std::to_string(offset + done) + ", shorter than the " +
                                 std::to_string(size_) + " bytes it had when opened");
    done += static_cast<size_t>(got);
  }
}

void write_file_atomic(const std::string& path, const std::string& bytes) {
  write_file_atomic(path, bytes.size(), [&](const ByteSink& sink) { sink(bytes.data(), bytes.size()); });
}

void write_file_atomic(const std::string& path, size_t size, const std::function<void(const ByteSink&)>& produce) {
  const std::string temp = temporary_name(path);
  const int fd = ::open(temp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) io_fail("cannot create", temp);
  const auto discard = [&] {
    const int saved = errno;
    ::close(fd);
    ::unlink(temp.c_str());
    errno = saved;
  };
  const int injected = injected_write_error();
  // The hook fails the write once half the data is on disk, as a disk filling up would.
  const size_t limit = injected != 0 ? size / 2 : size;
  size_t written = 0;
  const ByteSink sink = [&](const void* data, size_t n) {
    if (n > size - written)
      fail(Status::internal, "'" + temp + "': more than the " + std::to_string(size) + " bytes announced");
    const char* bytes = static_cast<const char*>(data);
    for (size_t done = 0; done < n;) {
      if (written == limit) {
        errno = injected;
        io_fail("cannot write", temp);
      }
      const ssize_t w = ::write(fd, bytes + done, std::min(n - done, limit - written));
      if (w < 0 && errno == EINTR) continue;
      if (w <= 0) io_fail("cannot write", temp);
      done += static_cast<size_t>(w);
      written += static_cast<size_t>(w);
    }
  };
  try {
    produce(sink);
    if (written != size)
      fail(Status::internal, "'" + temp + "': " + std::to_string(written) + " bytes written of the " +
                                 std::to_string(size) + " announced");
  } catch (...) {
    discard();
    throw;
  }
  const bool synced = ::fsync(fd) == 0;
  const int sync_errno = errno;
  const bool closed = ::close(fd) == 0;
  if (!synced || !closed) {
    const int saved = synced ? errno : sync_errno;
    ::unlink(temp.c_str());
    errno = saved;
    io_fail("cannot flush", temp);
  }
  if (::rename(temp.c_str(), path.c_str()) != 0) {
    const int saved = errno;
    ::unlink(temp.c_str());
    errno = saved;
    io_fail("cannot rename " + temp + " to", path);
  }
  const std::string dir = directory_of(path);
  const int dir_fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dir_fd >= 0) {  // best effort: some file systems refuse fsync on directories
    ::fsync(dir_fd);
    ::close(dir_fd);
  }
}

}  // namespace coamd::io
