// Hostile safetensors files (issue 15): every one a Status::format_error naming the file, found
// before any allocation the file's size does not justify. And failed writes (the atomic_file
// hook, COAMD_TEST_FAIL_WRITE): the previous file stays, the cause is reported, nothing is left.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <cstring>
#include <filesystem>

#include "io/atomic_file.h"
#include "io/safetensors.h"
#include "runtime/error.h"

namespace coamd::io {
namespace {

namespace fs = std::filesystem;

// A file with this header length field, header text and data bytes.
std::string file_of(uint64_t length, const std::string& header, const std::string& data = "") {
  std::string out(8, '\0');
  std::memcpy(out.data(), &length, 8);
  return out + header + data;
}
std::string file_of(const std::string& header, const std::string& data = "") {
  return file_of(header.size(), header, data);
}

void expect_format_error(const std::string& bytes, const std::vector<std::string>& needles) {
  try {
    Safetensors::parse(bytes, "hostile.safetensors");
    ADD_FAILURE() << "expected a format error containing '" << needles.front() << "'";
  } catch (const Error& e) {
    EXPECT_EQ(e.status(), Status::format_error) << e.what();
    EXPECT_NE(std::string(e.what()).find("hostile.safetensors"), std::string::npos) << e.what();
    for (const auto& n : needles)
      EXPECT_NE(std::string(e.what()).find(n), std::string::npos) << "'" << n << "' not in: " << e.what();
  }
}

const std::string kEightBytes(8, '\x01');

TEST(HostileSafetensors, HeaderLengthsBeyondTheFileAreRefused) {
  expect_format_error(file_of(uint64_t{1} << 62, "{}"), {"header of 4611686018427387904 bytes"});
  expect_format_error(file_of(~uint64_t{0}, "{}"), {"truncated or corrupt"});  // -1 as a signed length
  expect_format_error(file_of(1, "{}"), {"not valid JSON"});  // a header cut short
  // Over the 100 MiB limit although the file holds it.
  expect_format_error(file_of(std::string((100 << 20) + 8, ' ')), {"over the limit"});
}

TEST(HostileSafetensors, OffsetsOutsideTheFileOrOverlappingAreRefused) {
  expect_format_error(file_of(R"({"w":{"dtype":"F32","shape":[2],"data_offsets":[1099511627776,1099511627784]}})",
                              kEightBytes),
                      {"'w'", "ends at byte 1099511627784"});
  expect_format_error(file_of(R"({"w":{"dtype":"F32","shape":[2],"data_offsets":[-8,0]}})", kEightBytes),
                      {"'w'", "data_offsets", "-8"});
  // Two tensors over the same bytes: accepted before (the second replaced the first's range).
  expect_format_error(file_of(R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]},)"
                              R"("b":{"dtype":"I32","shape":[2],"data_offsets":[0,8]}})",
                              kEightBytes),
                      {"'a' and 'b' overlap"});
  expect_format_error(file_of(R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]},)"
                              R"("b":{"dtype":"F32","shape":[2],"data_offsets":[4,12]}})",
                              std::string(12, '\0')),
                      {"'b' starts at byte 4", "overlap or gap"});
}

TEST(HostileSafetensors, ShapesThatDoNotFitTheBytesAreRefused) {
  // 2^32 x 2^32 elements overflowed the element count to 0 and was accepted as an empty tensor.
  expect_format_error(file_of(R"({"w":{"dtype":"F32","shape":[4294967296,4294967296],"data_offsets":[0,0]}})"),
                      {"'w' [4294967296, 4294967296] needs more than the 0 bytes"});
  expect_format_error(file_of(R"({"w":{"dtype":"F32","shape":[1e300],"data_offsets":[0,8]}})", kEightBytes),
                      {"'w': shape", "1e+300", "not an integer"});
  expect_format_error(file_of(R"({"w":{"dtype":"F32","shape":[2.5],"data_offsets":[0,8]}})", kEightBytes),
                      {"not an integer"});
  expect_format_error(file_of(R"({"w":{"dtype":"F32","shape":[-2],"data_offsets":[0,8]}})", kEightBytes),
                      {"'w': shape", "-2"});
  expect_format_error(file_of(R"({"w":{"dtype":"F32","shape":[3],"data_offsets":[0,8]}})", kEightBytes),
                      {"needs more than the 8 bytes"});
  expect_format_error(file_of(R"({"w":{"dtype":"F32","shape":[1],"data_offsets":[0,8]}})", kEightBytes),
                      {"needs 4 bytes but its data_offsets span 8"});
  expect_format_error(file_of(R"({"w":{"dtype":"F64","shape":[1],"data_offsets":[0,8]}})", kEightBytes),
                      {"unsupported dtype F64"});
  expect_format_error(file_of(R"({"w":{"dtype":7,"shape":[2],"data_offsets":[0,8]}})", kEightBytes),
                      {"'w' has a malformed entry"});
}

TEST(HostileSafetensors, DeepOrHugeMetadataIsBounded) {
  std::string deep = R"({"__metadata__": {"a": )";
  for (int i = 0; i < 100000; ++i) deep += "[";
  expect_format_error(file_of(deep), {"nests deeper than 3 levels"});
  expect_format_error(file_of(R"({"__metadata__": {"a": {"b": "c"}}})"), {"metadata entry 'a' is not a string"});
  // A large but well-formed metadata value is data, not an attack: it is kept.
  const std::string big(1 << 20, 'm');
  const Safetensors f = Safetensors::parse(file_of(R"({"__metadata__": {"note": ")" + big + R"("}})"), "big");
  EXPECT_EQ(f.meta("note").size(), big.size());
}

fs::path scratch_dir(const std::string& test) {
  const fs::path dir = fs::path(COAMD_BINARY_DIR) / "test-scratch" / ("io-" + test + "-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

// Sets COAMD_TEST_FAIL_WRITE for one scope.
struct FailWrite {
  explicit FailWrite(const char* spec) { ::setenv("COAMD_TEST_FAIL_WRITE", spec, 1); }
  ~FailWrite() { ::unsetenv("COAMD_TEST_FAIL_WRITE"); }
};

TEST(AtomicFileFailures, AFailedWriteKeepsThePreviousFileAndReportsTheCause) {
  const fs::path dir = scratch_dir("atomic-inject");
  const std::string path = (dir / "ckpt.safetensors").string();
  Safetensors previous;
  previous.put("w", {3}, {1, 2, 3});
  write_safetensors(path, previous);
  Safetensors next;
  next.put("w", {4096}, std::vector<float>(4096, 7.0f));
  for (const auto& [spec, cause] : {std::pair<const char*, const char*>{"1:ENOSPC", "No space left on device"},
                                    {"1:EIO", "Input/output error"}}) {
    SCOPED_TRACE(spec);
    FailWrite hook(spec);
    try {
      write_safetensors(path, next);
      ADD_FAILURE() << "the injected failure did not happen";
    } catch (const Error& e) {
      EXPECT_EQ(e.status(), Status::io_error);
      EXPECT_NE(std::string(e.what()).find("cannot write"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(path + ".tmp."), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(cause), std::string::npos) << e.what();
    }
    EXPECT_EQ(read_safetensors(path).f32("w"), (std::vector<float>{1, 2, 3}));
    size_t entries = 0;
    for (const auto& e : fs::directory_iterator(dir)) entries += e.path() != path;
    EXPECT_EQ(entries, 0u) << "a temporary was left behind";
  }
  {
    // The hook fails only the n-th write of its value: the first two succeed here.
    FailWrite hook("3:ENOSPC");
    write_safetensors(path, next);
    write_safetensors(path, previous);
    EXPECT_THROW(write_safetensors(path, next), Error);
    write_safetensors(path, next);
  }
  EXPECT_EQ(read_safetensors(path).f32("w").size(), 4096u);
}

}  // namespace
}  // namespace coamd::io
