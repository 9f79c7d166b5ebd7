// Half-precision storage: the binary16 conversions against a reference that searches the table of
// every half in double precision (independent of Eigen's bit tricks), and F16 / BF16 files.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <nlohmann/json.hpp>
#include <random>

#include "expect_error.h"
#include "io/safetensors.h"
#include "runtime/error.h"

namespace coamd::io {
namespace {

using test::expect_error;

constexpr uint16_t kMaxFinite = 0x7bff;  // 65504
constexpr uint16_t kInf = 0x7c00;

// The value of half `bits` with its sign cleared, from the definition (finite ones only).
double half_magnitude(uint16_t bits) {
  const int exponent = (bits >> 10) & 31;
  const int mantissa = bits & 1023;
  return exponent == 0 ? std::ldexp(mantissa, -24) : std::ldexp(1024 + mantissa, exponent - 25);
}

// The nearest half to `x`, ties to the even mantissa; beyond the midpoint of 65504 and 65536 the
// correctly rounded result is inf.
uint16_t reference_f16(float x) {
  if (std::isnan(x)) return 0x7e00;
  const uint16_t sign = std::signbit(x) ? 0x8000 : 0;
  const double a = std::fabs(static_cast<double>(x));
  if (a >= 65520.0) return sign | kInf;
  // Halves 0..kMaxFinite increase with their bits: the first one not below a, and the one before.
  uint16_t lo = 0, hi = kMaxFinite;
  while (lo < hi) {
    const uint16_t mid = static_cast<uint16_t>((lo + hi) / 2);
    if (half_magnitude(mid) < a) lo = mid + 1; else hi = mid;
  }
  uint16_t best = lo;
  if (lo > 0) {
    const double up = half_magnitude(lo) - a, down = a - half_magnitude(lo - 1);
    if (down < up || (down == up && ((lo - 1) & 1) == 0)) best = lo - 1;
  }
  return sign | best;
}

double reference_decode(uint16_t bits) {
  const double sign = (bits & 0x8000) ? -1.0 : 1.0;
  const uint16_t magnitude = bits & 0x7fff;
  if (magnitude == kInf) return sign * std::numeric_limits<double>::infinity();
  if (magnitude > kInf) return std::numeric_limits<double>::quiet_NaN();
  return sign * half_magnitude(magnitude);
}

float bits_to_float(uint32_t bits) {
  float f;
  std::memcpy(&f, &bits, 4);
  return f;
}

uint64_t test_seed() { return ::testing::UnitTest::GetInstance()->random_seed(); }

void expect_converts(float x) {
  const uint16_t got = f16_from_float(x), want = reference_f16(x);
  if (std::isnan(x))
    EXPECT_TRUE((got & 0x7c00) == 0x7c00 && (got & 0x3ff) != 0) << "NaN gave 0x" << std::hex << got;
  else
    EXPECT_EQ(got, want) << std::hexfloat << x << ": got 0x" << std::hex << got << ", want 0x" << want;
}

TEST(Float16, EveryHalfDecodesToItsValue) {
  for (uint32_t b = 0; b <= 0xffff; ++b) {
    const double want = reference_decode(static_cast<uint16_t>(b));
    const float got = float_from_f16(static_cast<uint16_t>(b));
    if (std::isnan(want)) {
      EXPECT_TRUE(std::isnan(got)) << std::hex << b;
    } else {
      ASSERT_EQ(static_cast<double>(got), want) << std::hex << b;
      ASSERT_EQ(std::signbit(got), (b & 0x8000) != 0) << std::hex << b;  // -0 stays -0
    }
  }
}

TEST(Float16, EdgeValuesRoundToTheNearestHalfTiesToEven) {
  struct Case { float x; uint16_t bits; };
  const Case cases[] = {
      {0.0f, 0x0000}, {-0.0f, 0x8000},
      {65504.0f, kMaxFinite}, {-65504.0f, 0xfbff},
      {std::nextafter(65520.0f, 0.0f), kMaxFinite},  // just under the midpoint to inf
      {65520.0f, kInf}, {-65520.0f, 0xfc00},          // the midpoint: ties to even (inf)
      {1e6f, kInf}, {std::numeric_limits<float>::max(), kInf},
      {std::ldexp(1.0f, -14), 0x0400},                // smallest normal
      {std::ldexp(1023.0f, -24), 0x03ff},             // largest subnormal
      {std::ldexp(1.0f, -24), 0x0001},                // smallest subnormal
      {std::ldexp(1.0f, -25), 0x0000},                // halfway to it: to even, zero
      {-std::ldexp(1.0f, -25), 0x8000},
      {std::nextafter(std::ldexp(1.0f, -25), 1.0f), 0x0001},
      {std::ldexp(3.0f, -25), 0x0002},                // halfway between 1 and 2 ulps: to 2
      {std::ldexp(5.0f, -25), 0x0002},                // halfway between 2 and 3: to 2
      {std::ldexp(2047.0f, -25), 0x0400},             // halfway from the largest subnormal up
      {std::numeric_limits<float>::denorm_min(), 0x0000},
      {1.0f, 0x3c00}, {1.0f + std::ldexp(1.0f, -11), 0x3c00},          // tie: to 1 (even)
      {1.0f + 3 * std::ldexp(1.0f, -11), 0x3c02},                      // tie: to the even one up
      {std::nextafter(1.0f + std::ldexp(1.0f, -11), 2.0f), 0x3c01},
      {2048.0f + 1.0f, 0x6800}, {2048.0f + 3.0f, 0x6802},              // ties at a larger exponent
  };
  for (const Case& c : cases) {
    EXPECT_EQ(f16_from_float(c.x), c.bits) << std::hexfloat << c.x;
    EXPECT_EQ(reference_f16(c.x), c.bits) << "the reference disagrees at " << std::hexfloat << c.x;
  }
  expect_converts(std::numeric_limits<float>::quiet_NaN());
  EXPECT_EQ(f16_from_float(std::numeric_limits<float>::infinity()), kInf);
}

// Every half, every midpoint between neighbours (exact in float: 12 significant bits) and the
// floats on either side of each, in both signs.
TEST(Float16, EveryHalfAndEveryMidpointMatchTheReference) {
  for (uint16_t b = 0; b <= kMaxFinite; ++b) {
    const float h = static_cast<float>(half_magnitude(b));
    const float mid = static_cast<float>((half_magnitude(b) + (b == kMaxFinite ? 65536.0 : half_magnitude(b + 1))) / 2);
    for (const float x : {h, mid, std::nextafter(mid, 0.0f), std::nextafter(mid, 1e9f)}) {
      expect_converts(x);
      expect_converts(-x);
    }
    ASSERT_FALSE(HasFailure()) << "stopped at half 0x" << std::hex << b;
  }
}

TEST(Float16, RandomFloatsMatchTheReference) {
  std::mt19937_64 rng(test_seed());
  // Any bit pattern (most are far outside the half range), then magnitudes spread over the
  // half's exponents, subnormal to overflow.
  std::uniform_int_distribution<uint32_t> any;
  std::uniform_real_distribution<float> exponent(-27.0f, 17.0f), unit(-1.0f, 1.0f);
  for (int i = 0; i < 200000; ++i) {
    expect_converts(bits_to_float(any(rng)));
    expect_converts(unit(rng) * std::exp2(exponent(rng)));
    if (HasFailure()) break;
  }
}

TEST(Float16, BFloat16IsFloat32sUpperHalf) {
  EXPECT_EQ(float_from_bf16(0x3f80), 1.0f);
  EXPECT_EQ(float_from_bf16(0xc040), -3.0f);
  EXPECT_EQ(float_from_bf16(0x0001), std::ldexp(1.0f, -133));  // smallest subnormal
  EXPECT_TRUE(std::signbit(float_from_bf16(0x8000)));
  EXPECT_EQ(float_from_bf16(0x7f7f), std::ldexp(255.0f, 120));  // largest finite
}


// A file with float tensors of random values (and the edge cases), an int tensor and metadata.
Safetensors sample(uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> dist(-3.0f, 3.0f);
  Safetensors f("model.safetensors");
  std::vector<float> a(7 * 9);
  for (auto& v : a) v = dist(rng);
  a[0] = -0.0f;
  a[1] = 65504.0f;
  a[2] = std::ldexp(3.0f, -25);
  a[3] = std::nextafter(65520.0f, 0.0f);
  f.put("blocks.0.weight", {7, 9}, a);
  f.put("scalar", {}, {dist(rng)});
  f.put("empty", {0, 3}, {});
  f.put_i32("classes", {2}, {int32_t(rng()), -5});
  f.metadata["config"] = R"({"width": 8})";
  return f;
}

TEST(Float16Files, StoredAsF16TheFileIsHalfAndReadsBackAsRounded) {
  const Safetensors original = sample(test_seed());
  Safetensors half = original;
  half.store_floats_as(FloatStorage::f16);
  // In memory: each value rounded to its half, ints untouched.
  for (const auto& [name, t] : original.tensors()) {
    const HostTensor& h = half.tensor(name);
    EXPECT_EQ(h.i32, t.i32) << name;
    ASSERT_EQ(h.f32.size(), t.f32.size()) << name;
    for (size_t i = 0; i < t.f32.size(); ++i) {
      ASSERT_EQ(f16_from_float(h.f32[i]), reference_f16(t.f32[i])) << name << "[" << i << "]";
      ASSERT_EQ(static_cast<double>(h.f32[i]), reference_decode(reference_f16(t.f32[i]))) << name << "[" << i << "]";
    }
  }
  const std::string bytes = half.serialize();
  uint64_t length = 0;
  std::memcpy(&length, bytes.data(), 8);
  const auto header = nlohmann::json::parse(bytes.substr(8, length));
  EXPECT_EQ(header["blocks.0.weight"]["dtype"], "F16");
  EXPECT_EQ(header["scalar"]["dtype"], "F16");
  EXPECT_EQ(header["classes"]["dtype"], "I32");
  EXPECT_EQ(bytes.size() - 8 - length, (63 + 1) * 2 + 2 * 4u);

  const Safetensors read = Safetensors::parse(bytes, "model.safetensors");
  EXPECT_EQ(read.metadata, original.metadata);
  for (const auto& [name, t] : half.tensors()) {
    const HostTensor& r = read.tensor(name);
    EXPECT_EQ(r.shape, t.shape) << name;
    EXPECT_EQ(r.i32, t.i32) << name;
    ASSERT_EQ(r.f32.size(), t.f32.size()) << name;
    if (!t.f32.empty()) EXPECT_EQ(0, std::memcmp(r.f32.data(), t.f32.data(), t.f32.size() * 4)) << name;
  }
  EXPECT_TRUE(std::signbit(read.f32("blocks.0.weight")[0]));
  // A file read as F16 writes the same bytes again; storing it as F32 keeps the rounded values.
  EXPECT_EQ(read.serialize(), bytes);
  Safetensors wide = read;
  wide.store_floats_as(FloatStorage::f32);
  const Safetensors wide_read = Safetensors::parse(wide.serialize(), "wide.safetensors");
  EXPECT_EQ(wide_read.f32("blocks.0.weight"), read.f32("blocks.0.weight"));
  EXPECT_EQ(wide_read.tensor("blocks.0.weight").storage, FloatStorage::f32);
}

TEST(Float16Files, ValuesAHalfCannotHoldAreErrorsNamingTheFileAndTensor) {
  struct Bad { float value; const char* says; };
  const Bad bad[] = {{65520.0f, "beyond float16's range"},
                     {-70000.0f, "beyond float16's range"},
                     {std::numeric_limits<float>::infinity(), "finite"},
                     {std::numeric_limits<float>::quiet_NaN(), "finite"}};
  for (const Bad& b : bad) {
    Safetensors f = sample(test_seed());
    std::vector<float> v(5, 0.5f);
    v[3] = b.value;
    f.put("head.bias", {5}, v);
    expect_error([&] { f.store_floats_as(FloatStorage::f16); }, Status::numeric_error,
                 {"model.safetensors", "'head.bias'", "element 3", b.says});
    // Refused as a whole: nothing was rounded or marked.
    EXPECT_EQ(f.f32("blocks.0.weight"), sample(test_seed()).f32("blocks.0.weight"));
    EXPECT_EQ(f.tensor("blocks.0.weight").storage, FloatStorage::f32);
    // As F32 they are stored as given.
    f.store_floats_as(FloatStorage::f32);
    const Safetensors read = Safetensors::parse(f.serialize(), "x");
    EXPECT_EQ(0, std::memcmp(read.f32("head.bias").data(), v.data(), 20));
  }
}

// A file as another writer makes it: one 2-byte float tensor of the given dtype.
std::string two_byte_file(const std::string& dtype, const std::vector<uint16_t>& values) {
  const nlohmann::json header = {{"w", {{"dtype", dtype}, {"shape", nlohmann::json::array({values.size()})},
                                        {"data_offsets", {0, values.size() * 2}}}}};
  const std::string text = header.dump();
  std::string out(8, '\0');
  const uint64_t n = text.size();
  std::memcpy(out.data(), &n, 8);
  out += text;
  out.append(reinterpret_cast<const char*>(values.data()), values.size() * 2);
  return out;
}

TEST(Float16Files, OtherWritersF16AndBf16FilesAreRead) {
  const Safetensors h = Safetensors::parse(two_byte_file("F16", {0x3c00, 0x8001, 0x7bff, 0xc500}), "h.st");
  EXPECT_EQ(h.f32("w", {4}), (std::vector<float>{1.0f, -std::ldexp(1.0f, -24), 65504.0f, -5.0f}));
  const Safetensors b = Safetensors::parse(two_byte_file("BF16", {0x3f80, 0xc040, 0x0001}), "b.st");
  EXPECT_EQ(b.f32("w", {3}), (std::vector<float>{1.0f, -3.0f, std::ldexp(1.0f, -133)}));
  EXPECT_EQ(b.tensor("w").storage, FloatStorage::f32);
  // An inf or NaN (what a silent overflow writes) is refused; so is a size that is not 2 bytes each.
  for (const uint16_t bad : {uint16_t{0x7c00}, uint16_t{0xfc00}, uint16_t{0x7e00}})
    expect_error([&] { Safetensors::parse(two_byte_file("F16", {0x3c00, bad}), "bad.st"); }, Status::format_error,
                 {"bad.st", "'w'", "element 1", "finite"});
  expect_error([&] { Safetensors::parse(two_byte_file("BF16", {0x7f80}), "bad.st"); }, Status::format_error,
               {"'w'", "finite"});
  std::string odd = two_byte_file("F16", {0x3c00, 0x3c00});
  odd.resize(odd.size() - 1);
  expect_error([&] { Safetensors::parse(odd, "odd.st"); }, Status::format_error, {"odd.st", "'w'"});
}

}  // namespace
}  // namespace coamd::io
