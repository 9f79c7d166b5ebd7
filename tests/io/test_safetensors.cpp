#include "expect_error.h"
#include "io/safetensors.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <random>
#include <stdexcept>

#include "io/atomic_file.h"
#include "op_test.h"
#include "runtime/error.h"

namespace coamd::io {
namespace {

using test::expect_error;

namespace fs = std::filesystem;

// A fresh directory per test under the build tree.
fs::path scratch_dir(const std::string& test) {
  const fs::path dir = fs::path(COAMD_BINARY_DIR) / "test-scratch" /
                       ("io-" + test + "-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

Safetensors sample(uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> dist(-3.0f, 3.0f);
  Safetensors f;
  std::vector<float> a(2 * 3 * 5);
  for (auto& v : a) v = dist(rng);
  f.put("encoder.weight", {2, 3, 5}, a);
  f.put("scalar", {}, {dist(rng)});
  f.put("empty", {0, 4}, {});
  f.put_i32("rng.state", {3}, {int32_t(rng()), -7, 2147483647});
  f.metadata["config"] = R"({"width": 64, "latent": 64})";
  f.metadata["note"] = "unicode \xC3\xA9 and \"quotes\"";
  return f;
}

// Metadata and every tensor's dtype, storage, shape and bits.
void expect_same_contents(const Safetensors& got, const Safetensors& want) {
  EXPECT_EQ(got.metadata, want.metadata);
  ASSERT_EQ(got.tensors().size(), want.tensors().size());
  for (const auto& [name, t] : want.tensors()) {
    const HostTensor& u = got.tensor(name);
    EXPECT_EQ(u.dtype, t.dtype) << name;
    EXPECT_EQ(u.storage, t.storage) << name;
    EXPECT_EQ(u.shape, t.shape) << name;
    EXPECT_EQ(u.i32, t.i32) << name;
    ASSERT_EQ(u.f32.size(), t.f32.size()) << name;
    if (!t.f32.empty())  // memcmp of an empty vector's null data is undefined (UBSan)
      EXPECT_EQ(0, std::memcmp(u.f32.data(), t.f32.data(), t.f32.size() * 4)) << name;
  }
}

// n bytes that differ from their neighbours.
std::string patterned(size_t n) {
  std::string bytes(n, '\0');
  for (size_t i = 0; i < n; ++i) bytes[i] = static_cast<char>(i * 131 + 7);
  return bytes;
}

// A pipe holding `bytes` with its writer closed, read through its /proc/self/fd path: a file that
// has no size. The pipe's buffer must hold them, since nothing reads while they are written.
class PipeHolding {
 public:
  explicit PipeHolding(const std::string& bytes) {
    int fds[2];
    if (::pipe(fds) != 0) throw std::runtime_error("pipe() failed");
    read_end_ = fds[0];
    const bool whole = bytes.size() < 4096 &&
                       ::write(fds[1], bytes.data(), bytes.size()) == static_cast<ssize_t>(bytes.size());
    ::close(fds[1]);
    if (!whole) throw std::runtime_error("the pipe did not take all of its bytes");
  }
  ~PipeHolding() { ::close(read_end_); }
  std::string path() const { return "/proc/self/fd/" + std::to_string(read_end_); }

 private:
  int read_end_ = -1;
};

TEST(Safetensors, RoundTripKeepsEveryTensorAndMetadataBitExact) {
  const fs::path dir = scratch_dir("roundtrip");
  const std::string path = (dir / "a.safetensors").string();
  const Safetensors f = sample(::testing::UnitTest::GetInstance()->random_seed());
  write_safetensors(path, f);
  const Safetensors g = read_safetensors(path);
  expect_same_contents(g, f);
  EXPECT_EQ(g.f32("encoder.weight", {2, 3, 5}).size(), 30u);
  EXPECT_EQ(g.source(), path);
}

// The layout other safetensors readers expect: u64 length, JSON with dtype/shape/data_offsets.
TEST(Safetensors, HeaderFollowsTheFormat) {
  const std::string bytes = sample(1).serialize();
  uint64_t length = 0;
  std::memcpy(&length, bytes.data(), 8);
  ASSERT_LE(8 + length, bytes.size());
  EXPECT_EQ((8 + length) % 8, 0u);
  const auto header = nlohmann::json::parse(bytes.substr(8, length));
  EXPECT_EQ(header["encoder.weight"]["dtype"], "F32");
  EXPECT_EQ(header["encoder.weight"]["shape"], nlohmann::json::array({2, 3, 5}));
  EXPECT_EQ(header["rng.state"]["dtype"], "I32");
  EXPECT_EQ(header["__metadata__"]["config"], R"({"width": 64, "latent": 64})");
  size_t total = 0;
  for (auto it = header.begin(); it != header.end(); ++it)
    if (it.key() != "__metadata__") total += it.value()["data_offsets"][1].get<size_t>() -
                                             it.value()["data_offsets"][0].get<size_t>();
  EXPECT_EQ(total, bytes.size() - 8 - length);
}

TEST(Safetensors, TruncatedFileNamesTheFileAndTensor) {
  const fs::path dir = scratch_dir("truncated");
  const std::string path = (dir / "cut.safetensors").string();
  const std::string bytes = sample(2).serialize();
  write_file_atomic(path, bytes.substr(0, bytes.size() - 3));
  // Tensors are laid out in name order, so the last one ("scalar") is the one cut short.
  expect_error([&] { read_safetensors(path); }, Status::format_error, {path, "truncated", "'scalar'"});
  write_file_atomic(path, bytes.substr(0, 5));
  expect_error([&] { read_safetensors(path); }, Status::format_error, {path, "truncated"});
  write_file_atomic(path, bytes.substr(0, 40));
  expect_error([&] { read_safetensors(path); }, Status::format_error, {path, "header"});
}

TEST(Safetensors, CorruptHeadersAreFormatErrors) {
  const std::string bytes = sample(3).serialize();
  uint64_t length = 0;
  std::memcpy(&length, bytes.data(), 8);
  auto with_header = [&](const std::string& text) {
    std::string out(8, '\0');
    const uint64_t n = text.size();
    std::memcpy(out.data(), &n, 8);
    return out + text + bytes.substr(8 + length);
  };
  expect_error([&] { Safetensors::parse(with_header("{not json"), "x.st"); }, Status::format_error,
               {"x.st", "JSON"});
  expect_error([&] {
    Safetensors::parse(with_header(R"({"w":{"dtype":"F64","shape":[2],"data_offsets":[0,4]}})"), "x.st");
  }, Status::format_error, {"'w'", "F64"});
  expect_error([&] {
    Safetensors::parse(with_header(R"({"w":{"dtype":"F32","shape":[3],"data_offsets":[0,8]}})"), "x.st");
  }, Status::format_error, {"'w'", "needs 12 bytes"});
  expect_error([&] {
    Safetensors::parse(with_header(R"({"w":{"dtype":"F32","shape":[2]}})"), "x.st");
  }, Status::format_error, {"'w'", "malformed"});
  // Valid entries that leave bytes unaccounted for.
  expect_error([&] {
    Safetensors::parse(with_header(R"({"w":{"dtype":"F32","shape":[1],"data_offsets":[0,4]}})"), "x.st");
  }, Status::format_error, {"trailing"});
}

TEST(Safetensors, LookupsNameTheFileAndTensor) {
  const Safetensors f = Safetensors::parse(sample(4).serialize(), "ckpt.safetensors");
  expect_error([&] { f.f32("missing"); }, Status::format_error, {"ckpt.safetensors", "'missing'"});
  expect_error([&] { f.f32("rng.state"); }, Status::format_error, {"'rng.state'", "I32"});
  expect_error([&] { f.f32("encoder.weight", {5, 3, 2}); }, Status::format_error,
               {"'encoder.weight'", "[2, 3, 5]", "[5, 3, 2]"});
  expect_error([&] { f.meta("optimizer"); }, Status::format_error, {"'optimizer'"});
  Safetensors g;
  expect_error([&] { g.put("bad", {2, 2}, {1.0f}); }, Status::invalid_argument, {"'bad'"});
}

TEST(AtomicFile, ReplacesTheFileAndLeavesNoTemporaries) {
  const fs::path dir = scratch_dir("atomic");
  const std::string path = (dir / "f.bin").string();
  write_file_atomic(path, "first version");
  write_file_atomic(path, std::string("second\0version", 14));
  EXPECT_EQ(read_file(path), std::string("second\0version", 14));
  size_t files = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    ++files;
    EXPECT_EQ(e.path().filename(), "f.bin");
  }
  EXPECT_EQ(files, 1u);
}

// write_safetensors streams the file to disk a piece at a time (F16 tensors in blocks of 65,536
// halves): the bytes must be serialize()'s, at sizes around the block. read_safetensors reads
// them back a block at a time too.
TEST(Safetensors, AStreamedWriteIsByteIdenticalToSerialize) {
  const fs::path dir = scratch_dir("streamed");
  const uint64_t seed = test::fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> dist(-3.0f, 3.0f);
  for (const size_t n : {size_t(1), size_t(65535), size_t(65536), size_t(65537), size_t(3 * 65536 + 17)}) {
    SCOPED_TRACE(n);
    Safetensors f = sample(rng());
    std::vector<float> halves(n), full(n);
    for (auto& v : halves) v = dist(rng);
    for (auto& v : full) v = dist(rng);
    f.put("halves", {static_cast<int64_t>(n)}, halves);
    f.put("z.full", {static_cast<int64_t>(n)}, full);
    f.store_floats_as(FloatStorage::f16);
    const std::string path = (dir / "f.safetensors").string();
    write_safetensors(path, f);
    EXPECT_EQ(read_file(path), f.serialize());
    expect_same_contents(read_safetensors(path), f);
  }
}

// read_safetensors takes a regular file's tensors straight from the file, a piece at a time (the
// tests above), and what has no size, a pipe, whole.
TEST(Safetensors, APipeIsReadWhole) {
  const Safetensors f = sample(test::fresh_seed());
  const PipeHolding pipe(f.serialize());
  expect_same_contents(read_safetensors(pipe.path()), f);
}

// FileReader: exact pieces at any offset; a file that shrank since it was opened, a missing file
// and a pipe are io_errors naming the path.
TEST(AtomicFile, AFileReaderReadsPiecesAndRefusesAFileThatShrank) {
  const fs::path dir = scratch_dir("reader");
  const std::string path = (dir / "f").string();
  const std::string bytes = patterned(4097);
  write_file_atomic(path, bytes);
  const FileReader reader(path);
  EXPECT_EQ(reader.size(), bytes.size());
  std::string piece(100, '\0');
  reader.read(3997, 100, piece.data());
  EXPECT_EQ(piece, bytes.substr(3997));
  reader.read(0, 0, piece.data());
  fs::resize_file(path, 1000);
  expect_error([&] { reader.read(950, 100, piece.data()); }, Status::io_error,
               {path, "ends at byte 1000", "4097 bytes"});
  expect_error([&] { FileReader missing((dir / "none").string()); }, Status::io_error,
               {(dir / "none").string()});
  const PipeHolding pipe("bytes");
  expect_error([&] { FileReader from_pipe(pipe.path()); }, Status::io_error, {pipe.path(), "not a regular file"});
}

// A producer that gives other bytes than it announced, or throws, leaves the previous file and no
// temporary.
TEST(AtomicFile, AStreamedWriteOfTheWrongSizeOrThatThrowsLeavesThePreviousFile) {
  const fs::path dir = scratch_dir("atomic-stream");
  const std::string path = (dir / "f.bin").string();
  write_file_atomic(path, "previous");
  const std::string data = "0123456789";
  write_file_atomic(path, 10, [&](const ByteSink& sink) {
    sink(data.data(), 3);
    sink(data.data() + 3, 0);
    sink(data.data() + 3, 7);
  });
  EXPECT_EQ(read_file(path), data);
  expect_error([&] { write_file_atomic(path, 11, [&](const ByteSink& sink) { sink(data.data(), 10); }); },
               Status::internal, {"10 bytes written of the 11 announced"});
  expect_error([&] { write_file_atomic(path, 9, [&](const ByteSink& sink) { sink(data.data(), 10); }); },
               Status::internal, {"more than the 9 bytes announced"});
  expect_error(
      [&] {
        write_file_atomic(path, 10, [&](const ByteSink& sink) {
          sink(data.data(), 5);
          fail(Status::numeric_error, "the producer's own error");
        });
      },
      Status::numeric_error, {"the producer's own error"});
  EXPECT_EQ(read_file(path), data);
  size_t files = 0;
  for (const auto& e : fs::directory_iterator(dir)) files += e.path() != path;
  EXPECT_EQ(files, 0u) << "a temporary was left behind";
}

// read_file reads files of any size, and what has no size: a pipe, a /proc file (size 0).
TEST(AtomicFile, ReadsRegularFilesPipesAndProcFiles) {
  const fs::path dir = scratch_dir("read");
  for (const size_t n : {size_t(0), size_t(1), size_t(4097), size_t(1) << 20}) {
    const std::string bytes = patterned(n);
    write_file_atomic((dir / "f").string(), bytes);
    EXPECT_EQ(read_file((dir / "f").string()), bytes) << n;
  }
  EXPECT_NE(read_file("/proc/self/status").find("Pid:"), std::string::npos);
  const PipeHolding pipe("bytes through a pipe");
  EXPECT_EQ(read_file(pipe.path()), "bytes through a pipe");
}

TEST(AtomicFile, FailuresAreIoErrorsNamingThePath) {
  const fs::path dir = scratch_dir("atomic-fail");
  const std::string missing = (dir / "no-such-dir" / "f.bin").string();
  expect_error([&] { write_file_atomic(missing, "x"); }, Status::io_error, {"no-such-dir"});
  expect_error([&] { read_file(missing); }, Status::io_error, {missing});
  // A rename over a directory fails: the directory survives and no temporary is left behind.
  const fs::path target = dir / "a-directory";
  fs::create_directory(target);
  expect_error([&] { write_file_atomic(target.string(), "x"); }, Status::io_error, {target.string()});
  EXPECT_TRUE(fs::is_directory(target));
  size_t entries = 0;
  for (const auto& e : fs::directory_iterator(dir)) entries += e.path() != target;
  EXPECT_EQ(entries, 0u);
}

}  // namespace
}  // namespace coamd::io
