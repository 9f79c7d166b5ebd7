// safetensors: the header and tensor parser, then a serialize / parse round trip of what it
// accepted (the same tensors, bit for bit, and the same metadata).
#include <algorithm>
#include <cstring>

#include "fuzz_common.h"
#include "io/safetensors.h"

using namespace coamd;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  io::Safetensors file;
  if (!fuzz::accepts([&] { file = io::Safetensors::parse(fuzz::bytes_of(data, size), "fuzz.safetensors"); }))
    return 0;
  size_t bytes = 0;
  for (const auto& [name, t] : file.tensors()) {
    const size_t n = t.dtype == DType::f32 ? t.f32.size() : t.i32.size();
    fuzz::check(static_cast<int64_t>(n) == shape_numel(t.shape), "a tensor holds its shape's elements");
    bytes += n * 4;
  }
  fuzz::check(bytes <= size, "tensor data is bounded by the file");
  const std::string again = file.serialize();
  io::Safetensors back;
  fuzz::check(fuzz::accepts([&] { back = io::Safetensors::parse(again, "round trip"); }), "a serialized file parses");
  fuzz::check(back.metadata == file.metadata, "metadata survives a round trip");
  fuzz::check(back.tensors().size() == file.tensors().size(), "tensors survive a round trip");
  for (const auto& [name, t] : file.tensors()) {
    const auto& u = back.tensor(name);
    fuzz::check(u.dtype == t.dtype && u.shape == t.shape && u.i32 == t.i32 &&
                    std::equal(t.f32.begin(), t.f32.end(), u.f32.begin(), u.f32.end(),
                               [](float a, float b) { return std::memcmp(&a, &b, 4) == 0; }),
                "a tensor survives a round trip bit for bit");
  }
  return 0;
}
