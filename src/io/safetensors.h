// The safetensors format (8-byte little-endian header length, a JSON header, then raw
// little-endian data): F32 and I32 tensors plus the `__metadata__` string map, which carries the
// config JSON, normalisation statistics and training state of a checkpoint.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "runtime/tensor.h"

namespace coamd::io {

struct HostTensor {
  DType dtype = DType::f32;
  Shape shape;
  std::vector<float> f32;    // when dtype == f32
  std::vector<int32_t> i32;  // when dtype == i32
};

class Safetensors {
 public:
  std::map<std::string, std::string> metadata;

  void put(const std::string& name, const Shape& shape, std::vector<float> values);
  void put_i32(const std::string& name, const Shape& shape, std::vector<int32_t> values);

  bool has(const std::string& name) const { return tensors_.count(name) != 0; }
  // Both throw Status::format_error naming the file and the tensor when it is missing or its
  // dtype or shape differs from the expected one (an empty expected shape accepts any).
  const std::vector<float>& f32(const std::string& name, const Shape& expected = {}) const;
  const std::vector<int32_t>& i32(const std::string& name, const Shape& expected = {}) const;
  const HostTensor& tensor(const std::string& name) const;
  // Throws Status::format_error naming the file and key when the key is missing.
  const std::string& meta(const std::string& key) const;

  const std::map<std::string, HostTensor>& tensors() const { return tensors_; }
  const std::string& source() const { return source_; }  // the file it was read from

  // The file's bytes; tensors are laid out in name order.
  std::string serialize() const;
  // Parses `bytes`; `source` names the file in error messages.
  static Safetensors parse(const std::string& bytes, const std::string& source);

 private:
  const HostTensor& checked(const std::string& name, DType dtype, const Shape& expected) const;
  std::map<std::string, HostTensor> tensors_;
  std::string source_ = "<memory>";
};

// Atomic write (io/atomic_file.h) and whole-file read with format checks.
void write_safetensors(const std::string& path, const Safetensors& file);
Safetensors read_safetensors(const std::string& path);

}  // namespace coamd::io
