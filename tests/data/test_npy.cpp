// NPY reading and writing: round trips, the real shared files, row ranges, and every malformed case.
#include <cmath>
#include <cstring>
#include <fstream>

#include "data/npy.h"
#include "data_test.h"

namespace coamd::test {
namespace {

using data::ArrayD;
using data::ArrayF;

void write_raw(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

// A hand-made .npy: version major, the dict text, and raw data bytes (no alignment padding).
std::string handmade(int major, const std::string& dict, const std::string& payload) {
  std::string bytes("\x93NUMPY", 6);
  bytes += static_cast<char>(major);
  bytes += '\0';
  const size_t n = dict.size();
  const int len_size = major == 1 ? 2 : 4;
  for (int i = 0; i < len_size; ++i) bytes += static_cast<char>((n >> (8 * i)) & 0xff);
  return bytes + dict + payload;
}

std::string floats(std::initializer_list<float> values) {
  std::string bytes(values.size() * 4, '\0');
  std::memcpy(&bytes[0], values.begin(), bytes.size());
  return bytes;
}

TEST(Npy, RoundTripsFloatAndDoubleOfAnyRank) {
  TempDir dir;
  for (const std::vector<int64_t>& shape : std::vector<std::vector<int64_t>>{{}, {5}, {3, 4}, {2, 0, 3}, {2, 3, 4, 5}}) {
    int64_t n = 1;
    for (auto d : shape) n *= d;
    ArrayF f{shape, std::vector<float>(n)};
    ArrayD d{shape, std::vector<double>(n)};
    for (int64_t i = 0; i < n; ++i) {
      f.data[i] = 0.25f * static_cast<float>(i) - 3.0f;
      d.data[i] = 1.0 / (i + 3.0);
    }
    data::write_npy(dir / "f.npy", f);
    data::write_npy(dir / "d.npy", d);
    const auto f2 = data::read_npy<float>(dir / "f.npy");
    const auto d2 = data::read_npy<double>(dir / "d.npy");
    EXPECT_EQ(f2.shape, shape);
    EXPECT_EQ(f2.data, f.data);
    EXPECT_EQ(d2.shape, shape);
    EXPECT_EQ(d2.data, d.data);
    // Cross conversions: float64 read as float rounds, float32 read as double is exact.
    const auto as_float = data::read_npy<float>(dir / "d.npy");
    for (int64_t i = 0; i < n; ++i) EXPECT_EQ(as_float.data[i], static_cast<float>(d.data[i]));
    const auto as_double = data::read_npy<double>(dir / "f.npy");
    for (int64_t i = 0; i < n; ++i) EXPECT_EQ(as_double.data[i], static_cast<double>(f.data[i]));
    // numpy's own layout: data aligned to 64 bytes, header ends with a newline.
    const data::NpyFile file(dir / "f.npy");
    EXPECT_EQ(file.header().data_offset % 64, 0);
  }
  // The atomic writer leaves no temp files behind.
  int files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir.path())) files += entry.is_regular_file();
  EXPECT_EQ(files, 2);
}

TEST(Npy, ReadsVersion2HeadersAndDoubleQuotes) {
  TempDir dir;
  write_raw(dir / "v2.npy", handmade(2, "{\"descr\": \"<f4\", \"fortran_order\": False, \"shape\": (2, 1)}\n",
                                     floats({1.5f, -2.0f})));
  const auto a = data::read_npy(dir / "v2.npy");
  EXPECT_EQ(a.shape, (std::vector<int64_t>{2, 1}));
  EXPECT_EQ(a.data, (std::vector<float>{1.5f, -2.0f}));
}

TEST(Npy, ReadsRowRanges) {
  TempDir dir;
  ArrayF a{{6, 2, 3}, std::vector<float>(36)};
  for (int i = 0; i < 36; ++i) a.data[i] = static_cast<float>(i);
  data::write_npy(dir / "a.npy", a);
  const auto rows = data::read_npy_rows(dir / "a.npy", 2, 3);
  EXPECT_EQ(rows.shape, (std::vector<int64_t>{3, 2, 3}));
  EXPECT_EQ(rows.data, std::vector<float>(a.data.begin() + 12, a.data.begin() + 30));
  EXPECT_EQ(data::read_npy_rows(dir / "a.npy", 6, 0).size(), 0);
  expect_error([&] { data::read_npy_rows(dir / "a.npy", 4, 3); }, Status::invalid_argument, {"a.npy", "[4, 7)"});
  expect_error([&] { data::read_npy_rows(dir / "a.npy", -1, 1); }, Status::invalid_argument, {"a.npy"});
}

TEST(Npy, ReadsTheHumanML3DSample) {
  COAMD_REQUIRE_SHARED(path, "data/humanml3d_sample/new_joints/000000.npy");
  const auto a = data::read_npy(path);
  ASSERT_EQ(a.shape, (std::vector<int64_t>{116, 22, 3}));
  // Canonical HumanML3D: root XZ of frame 0 at the origin, the pelvis ~0.8-1 m above the floor.
  EXPECT_NEAR(a.data[0], 0.0f, 1e-3f);
  EXPECT_NEAR(a.data[2], 0.0f, 1e-3f);
  EXPECT_GT(a.data[1], 0.7f);
  EXPECT_LT(a.data[1], 1.1f);
}

TEST(Npy, ReadsFrameRangesOfTheLargeBandaiFile) {
  COAMD_REQUIRE_SHARED(path, "data/bandai2/joints.npy");
  data::NpyFile file(path);
  ASSERT_EQ(file.header().shape, (std::vector<int64_t>{255651, 22, 3}));
  const auto last = file.read_rows<float>(255650, 1);
  const auto tail = file.read_rows<float>(255640, 11);
  ASSERT_EQ(last.size(), 66);
  for (int i = 0; i < 66; ++i) EXPECT_EQ(last.data[i], tail.data[10 * 66 + i]);
  // Floored clips: y >= 0 everywhere, and every value finite and in a plausible range (metres).
  for (size_t i = 0; i < tail.data.size(); ++i) {
    EXPECT_TRUE(std::isfinite(tail.data[i]));
    if (i % 3 == 1) {
      EXPECT_GE(tail.data[i], 0.0f);
    }
    EXPECT_LT(std::abs(tail.data[i]), 100.0f);
  }
}

TEST(Npy, RejectsMalformedFilesNamingTheFileAndTheProblem) {
  TempDir dir;
  const std::string good_dict = "{'descr': '<f4', 'fortran_order': False, 'shape': (2,), }\n";
  const std::string two = floats({1.0f, 2.0f});
  struct Case {
    std::string name, bytes, fragment;
  };
  const std::vector<Case> cases = {
      {"magic.npy", "NUMPY\x01\x00garbage", "bad magic"},
      {"empty.npy", "", "bad magic"},
      {"version.npy", handmade(7, good_dict, two), "version 7"},
      {"fortran.npy", handmade(1, "{'descr': '<f4', 'fortran_order': True, 'shape': (2,), }", two), "Fortran"},
      {"big.npy", handmade(1, "{'descr': '>f4', 'fortran_order': False, 'shape': (2,), }", two), "big-endian"},
      {"object.npy", handmade(1, "{'descr': '|O', 'fortran_order': False, 'shape': (2,), }", two), "object"},
      {"int.npy", handmade(1, "{'descr': '<i4', 'fortran_order': False, 'shape': (2,), }", two), "'<i4'"},
      {"half.npy", handmade(1, "{'descr': '<f2', 'fortran_order': False, 'shape': (2,), }", two), "'<f2'"},
      {"struct.npy", handmade(1, "{'descr': [('a', '<f4')], 'fortran_order': False, 'shape': (2,), }", two),
       "structured"},
      {"truncated.npy", handmade(1, good_dict, floats({1.0f})), "truncated data"},
      {"shortheader.npy", handmade(1, good_dict, "").substr(0, 30), "truncated header"},
      {"nokey.npy", handmade(1, "{'descr': '<f4', 'shape': (2,), }", two), "lacks"},
      {"extrakey.npy", handmade(1, "{'descr': '<f4', 'fortran_order': False, 'shape': (2,), 'x': 'y'}", two),
       "unexpected header key 'x'"},
      {"negshape.npy", handmade(1, "{'descr': '<f4', 'fortran_order': False, 'shape': (-2,), }", two), "shape"},
      {"notdict.npy", handmade(1, "descr", two), "expected '{'"},
      {"unterminated.npy", handmade(1, "{'descr: <f4", two), "unterminated"},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.name);
    write_raw(dir / c.name, c.bytes);
    expect_error([&] { data::read_npy(dir / c.name); }, Status::format_error, {c.name, c.fragment});
  }
  expect_error([&] { data::read_npy(dir / "missing.npy"); }, Status::io_error, {"missing.npy"});
  const float one = 1.0f;
  expect_error([&] { data::write_npy(dir / "no/such/dir/x.npy", &one, {1}); }, Status::io_error, {"no/such/dir"});
}

}  // namespace
}  // namespace coamd::test
