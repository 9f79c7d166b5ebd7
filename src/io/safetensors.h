// The safetensors format (8-byte little-endian header length, a JSON header, then raw
// little-endian data): F32 and I32 tensors plus the `__metadata__` string map, which carries the
// config JSON, normalisation statistics and training state of a checkpoint. Float tensors may also
// be stored as F16 (IEEE binary16, what model bundles use to halve their size) or read from BF16;
// in memory they are float32 either way, so every reader of a file takes all three.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "io/atomic_file.h"
#include "runtime/tensor.h"

namespace coamd::io {

// How a float tensor is laid out in the file.
enum class FloatStorage { f32, f16 };

struct HostTensor {
  DType dtype = DType::f32;
  Shape shape;
  std::vector<float> f32;    // when dtype == f32
  std::vector<int32_t> i32;  // when dtype == i32
  // When dtype == f32. F16 only holds values that are exact halves (store_floats_as rounds them),
  // so writing loses nothing more; a tensor read from BF16 is written back as F32.
  FloatStorage storage = FloatStorage::f32;
};

// binary16 conversions (Eigen::half): the half nearest `value`, ties to even, subnormals and
// signed zeros kept; a magnitude that rounds beyond 65504 gives ±inf and NaN a NaN, which
// Safetensors::store_floats_as refuses.
uint16_t f16_from_float(float value);
float float_from_f16(uint16_t bits);
float float_from_bf16(uint16_t bits);

class Safetensors {
 public:
  Safetensors() = default;
  // `source` names the file in error messages (a file derived from another keeps its name).
  explicit Safetensors(std::string source) : source_(std::move(source)) {}

  std::map<std::string, std::string> metadata;

  void put(const std::string& name, const Shape& shape, std::vector<float> values);
  void put_i32(const std::string& name, const Shape& shape, std::vector<int32_t> values);

  bool has(const std::string& name) const { return tensors_.count(name) != 0; }
  // Both throw Status::format_error naming the file and the tensor when it is missing or its
  // dtype or shape differs from the expected one (an empty expected shape accepts any).
  const std::vector<float>& f32(const std::string& name, const Shape& expected = {}) const;
  const std::vector<int32_t>& i32(const std::string& name, const Shape& expected = {}) const;
  const HostTensor& tensor(const std::string& name) const;
  // Stores every float tensor as `storage`. For f16 each value is rounded to its half in place,
  // so this object holds what the file will; Status::numeric_error naming the file, the tensor and
  // the element when a value is NaN, infinite or rounds beyond float16's 65504 (weights must be
  // finite, and an overflow would turn into inf silently); the file is then left as it was.
  void store_floats_as(FloatStorage storage);
  // Throws Status::format_error naming the file and key when the key is missing.
  const std::string& meta(const std::string& key) const;

  const std::map<std::string, HostTensor>& tensors() const { return tensors_; }
  const std::string& source() const { return source_; }  // the file it was read from

  // The file's bytes; tensors are laid out in name order.
  std::string serialize() const;
  // Parses `bytes`; `source` names the file in error messages.
  static Safetensors parse(const std::string& bytes, const std::string& source);

 private:
  friend void write_safetensors(const std::string& path, const Safetensors& file);
  friend Safetensors read_safetensors(const std::string& path);
  // Copies `n` bytes of the input at `offset` into `dst`.
  using ReadAt = std::function<void(size_t offset, size_t n, void* dst)>;
  // parse() of an input of `size` bytes taken in pieces: read_safetensors reads a file's tensors
  // straight into their vectors, so a checkpoint is never in memory twice.
  static Safetensors parse_pieces(size_t size, const ReadAt& read, const std::string& source);
  // serialize() in pieces, so that write_safetensors streams a checkpoint to disk rather than
  // holding its bytes whole beside the tensors: the padded JSON header, the file's size with that
  // header, and the file's bytes handed to a sink in order.
  std::string header_text() const;
  size_t serialized_size(const std::string& header) const;
  void serialize_to(const std::string& header, const ByteSink& sink) const;
  const HostTensor& checked(const std::string& name, DType dtype, const Shape& expected) const;
  std::map<std::string, HostTensor> tensors_;
  std::string source_ = "<memory>";
};

// Atomic write (io/atomic_file.h) and read with format checks.
void write_safetensors(const std::string& path, const Safetensors& file);
Safetensors read_safetensors(const std::string& path);

}  // namespace coamd::io
