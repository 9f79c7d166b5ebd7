#include "io/safetensors.h"

#include <sys/stat.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <nlohmann/json.hpp>

#include "io/atomic_file.h"
#include "io/json_fields.h"
#include "runtime/error.h"

namespace coamd::io {
namespace {

using nlohmann::json;

static_assert(sizeof(float) == 4 && sizeof(int32_t) == 4, "4-byte elements");

[[noreturn]] void format_fail(const std::string& source, const std::string& what) {
  fail(Status::format_error, "safetensors file '" + source + "': " + what);
}

// The reference implementation's limit; checkpoints here have headers of a few KiB.
constexpr uint64_t kMaxHeaderBytes = 100 << 20;
constexpr int kMaxHeaderDepth = 3;
// F16 and BF16 tensors are converted this many values at a time, writing and reading: a whole
// tensor's halves would be one more copy of it.
constexpr size_t kHalfBlock = size_t(1) << 16;

// A JSON array of integers in [0, T's max].
template <class T>
std::vector<T> non_negative_integers(const json& value, const std::string& source, const std::string& what) {
  if (!value.is_array()) format_fail(source, what + " is not an array");
  std::vector<T> out;
  for (const json& v : value) {
    const bool negative = v.is_number_integer() && !v.is_number_unsigned() && v.get<int64_t>() < 0;
    if (!detail::json_fits<T>(v) || negative)
      format_fail(source, what + " holds " + v.dump() + ", not an integer in range");
    out.push_back(v.get<T>());
  }
  return out;
}

const char* dtype_tag(DType d) { return d == DType::f32 ? "F32" : "I32"; }

// The file's dtypes: what each becomes in memory, how it is written back, and its element size.
struct StoredType {
  DType dtype;
  FloatStorage storage;  // BF16 is written back as F32
  size_t bytes;
  float (*to_float)(uint16_t);  // for the 2-byte float types
};
bool stored_type(const std::string& tag, StoredType& out) {
  if (tag == "F32") out = {DType::f32, FloatStorage::f32, 4, nullptr};
  else if (tag == "I32") out = {DType::i32, FloatStorage::f32, 4, nullptr};
  else if (tag == "F16") out = {DType::f32, FloatStorage::f16, 2, float_from_f16};
  else if (tag == "BF16") out = {DType::f32, FloatStorage::f32, 2, float_from_bf16};
  else return false;
  return true;
}

bool stored_as_f16(const HostTensor& t) { return t.dtype == DType::f32 && t.storage == FloatStorage::f16; }

size_t stored_bytes(const HostTensor& t) {
  return static_cast<size_t>(shape_numel(t.shape)) * (stored_as_f16(t) ? 2 : 4);
}

std::string element_string(float v) {
  char text[32];
  std::snprintf(text, sizeof text, "%.9g", v);
  return text;
}

}  // namespace

uint16_t f16_from_float(float value) { return Eigen::numext::bit_cast<uint16_t>(Eigen::half(value)); }

float float_from_f16(uint16_t bits) { return static_cast<float>(Eigen::half(Eigen::half_impl::raw_uint16_to_half(bits))); }

// bfloat16 is float32's upper half.
float float_from_bf16(uint16_t bits) {
  const uint32_t wide = static_cast<uint32_t>(bits) << 16;
  float out;
  std::memcpy(&out, &wide, 4);
  return out;
}

void Safetensors::put(const std::string& name, const Shape& shape, std::vector<float> values) {
  require(shape_numel(shape) == static_cast<int64_t>(values.size()),
          "safetensors: tensor '" + name + "' " + shape_string(shape) + " given " +
              std::to_string(values.size()) + " values");
  HostTensor& t = tensors_[name];
  t = HostTensor{DType::f32, shape, std::move(values), {}};
}

void Safetensors::put_i32(const std::string& name, const Shape& shape, std::vector<int32_t> values) {
  require(shape_numel(shape) == static_cast<int64_t>(values.size()),
          "safetensors: tensor '" + name + "' " + shape_string(shape) + " given " +
              std::to_string(values.size()) + " values");
  HostTensor& t = tensors_[name];
  t = HostTensor{DType::i32, shape, {}, std::move(values)};
}

const HostTensor& Safetensors::tensor(const std::string& name) const {
  const auto it = tensors_.find(name);
  if (it == tensors_.end()) format_fail(source_, "has no tensor '" + name + "'");
  return it->second;
}

void Safetensors::store_floats_as(FloatStorage storage) {
  // Every value is checked before any changes, so a refused file is left as it was.
  for (const int pass : {0, 1})
    for (auto& [name, t] : tensors_) {
      if (t.dtype != DType::f32) continue;
      if (pass == 1) t.storage = storage;
      if (storage != FloatStorage::f16) continue;
      for (size_t i = 0; i < t.f32.size(); ++i) {
        const float half = float_from_f16(f16_from_float(t.f32[i]));
        if (pass == 1) {
          t.f32[i] = half;
        } else if (!std::isfinite(half)) {
          fail(Status::numeric_error,
               "safetensors file '" + source_ + "': tensor '" + name + "' element " + std::to_string(i) + " is " +
                   element_string(t.f32[i]) +
                   (std::isfinite(t.f32[i]) ? ", beyond float16's range (65504): store it as F32"
                                            : ": weights must be finite"));
        }
      }
    }
}

const HostTensor& Safetensors::checked(const std::string& name, DType dtype,
                                       const Shape& expected) const {
  const HostTensor& t = tensor(name);
  if (t.dtype != dtype)
    format_fail(source_, "tensor '" + name + "' is " + dtype_tag(t.dtype) + ", expected " +
                             dtype_tag(dtype));
  if (!expected.empty() && t.shape != expected)
    format_fail(source_, "tensor '" + name + "' has shape " + shape_string(t.shape) +
                             ", expected " + shape_string(expected));
  return t;
}

const std::vector<float>& Safetensors::f32(const std::string& name, const Shape& expected) const {
  return checked(name, DType::f32, expected).f32;
}

const std::vector<int32_t>& Safetensors::i32(const std::string& name, const Shape& expected) const {
  return checked(name, DType::i32, expected).i32;
}

const std::string& Safetensors::meta(const std::string& key) const {
  const auto it = metadata.find(key);
  if (it == metadata.end()) format_fail(source_, "has no metadata entry '" + key + "'");
  return it->second;
}

std::string Safetensors::header_text() const {
  json header = json::object();
  size_t offset = 0;
  for (const auto& [name, t] : tensors_) {
    const size_t bytes = stored_bytes(t);
    header[name] = {{"dtype", stored_as_f16(t) ? "F16" : dtype_tag(t.dtype)}, {"shape", t.shape},
                    {"data_offsets", {offset, offset + bytes}}};
    offset += bytes;
  }
  if (!metadata.empty()) header["__metadata__"] = metadata;
  std::string text = header.dump();
  text.append((8 - text.size() % 8) % 8, ' ');  // keeps the data 8-byte aligned
  return text;
}

size_t Safetensors::serialized_size(const std::string& header) const {
  size_t bytes = 8 + header.size();
  for (const auto& entry : tensors_) bytes += stored_bytes(entry.second);
  return bytes;
}

// The host is little-endian (x86, ARM as used here), as the format requires: raw copies suffice.
void Safetensors::serialize_to(const std::string& header, const ByteSink& sink) const {
  const uint64_t length = header.size();
  sink(&length, 8);
  sink(header.data(), header.size());
  std::vector<uint16_t> halves;
  for (const auto& entry : tensors_) {
    const HostTensor& t = entry.second;
    if (stored_as_f16(t)) {
      for (size_t i = 0; i < t.f32.size(); i += kHalfBlock) {
        const size_t n = std::min(kHalfBlock, t.f32.size() - i);
        halves.resize(n);
        for (size_t k = 0; k < n; ++k) halves[k] = f16_from_float(t.f32[i + k]);
        sink(halves.data(), n * 2);
      }
    } else if (t.dtype == DType::f32) {
      sink(t.f32.data(), t.f32.size() * 4);
    } else {
      sink(t.i32.data(), t.i32.size() * 4);
    }
  }
}

std::string Safetensors::serialize() const {
  const std::string header = header_text();
  std::string out;
  out.reserve(serialized_size(header));
  serialize_to(header, [&](const void* data, size_t bytes) { out.append(static_cast<const char*>(data), bytes); });
  return out;
}

Safetensors Safetensors::parse(const std::string& bytes, const std::string& source) {
  return parse_pieces(
      bytes.size(),
      [&](size_t offset, size_t n, void* dst) { std::memcpy(dst, bytes.data() + offset, n); }, source);
}

Safetensors Safetensors::parse_pieces(size_t size, const ReadAt& read, const std::string& source) {
  Safetensors file(source);
  if (size < 8) format_fail(source, "is truncated: " + std::to_string(size) + " bytes, no header");
  uint64_t length = 0;
  read(0, 8, &length);
  if (length > size - 8)
    format_fail(source, "is truncated or corrupt: header of " + std::to_string(length) +
                            " bytes but only " + std::to_string(size - 8) + " follow");
  if (length > kMaxHeaderBytes)
    format_fail(source, "header of " + std::to_string(length) + " bytes is over the limit of " +
                            std::to_string(kMaxHeaderBytes));
  std::string text(static_cast<size_t>(length), '\0');
  read(8, text.size(), text.data());
  json header;
  try {
    // The header is an object of tensor entries (their shape and offsets arrays) and a string
    // map: deeper nesting is malformed, and refusing it early bounds the parse's memory.
    const json::parser_callback_t shallow = [&](int depth, json::parse_event_t, json&) {
      if (depth > kMaxHeaderDepth)
        format_fail(source, "header nests deeper than " + std::to_string(kMaxHeaderDepth) + " levels");
      return true;
    };
    header = json::parse(text, shallow);
  } catch (const json::exception& e) {
    format_fail(source, std::string("header is not valid JSON: ") + e.what());
  }
  if (!header.is_object()) format_fail(source, "header is not a JSON object");
  const size_t data_start = 8 + text.size();
  const size_t data_size = size - data_start;

  // Every entry is checked, and their byte ranges must tile the data section without gaps or
  // overlap, before any tensor is read: a corrupt header then never makes the reader allocate
  // more than the file holds.
  struct Entry {
    std::string name;
    HostTensor tensor;
    StoredType stored;
    size_t begin, elements;
  };
  std::vector<Entry> entries;
  std::map<size_t, std::pair<size_t, std::string>> ranges;
  for (auto it = header.begin(); it != header.end(); ++it) {
    const std::string& name = it.key();
    if (name == "__metadata__") {
      if (!it->is_object()) format_fail(source, "__metadata__ is not an object");
      for (auto m = it->begin(); m != it->end(); ++m) {
        if (!m->is_string()) format_fail(source, "metadata entry '" + m.key() + "' is not a string");
        file.metadata[m.key()] = m->get<std::string>();
      }
      continue;
    }
    HostTensor t;
    StoredType stored{};
    size_t begin = 0, end = 0;
    try {
      const std::string dtype = it->at("dtype").get<std::string>();
      if (!stored_type(dtype, stored))
        format_fail(source, "tensor '" + name + "' has unsupported dtype " + dtype +
                                " (F32, F16, BF16 and I32 are read)");
      t.dtype = stored.dtype;
      t.storage = stored.storage;
      t.shape = non_negative_integers<int64_t>(it->at("shape"), source, "tensor '" + name + "': shape");
      const auto offsets =
          non_negative_integers<size_t>(it->at("data_offsets"), source, "tensor '" + name + "': data_offsets");
      if (offsets.size() != 2) format_fail(source, "tensor '" + name + "': data_offsets needs 2 values");
      begin = offsets[0];
      end = offsets[1];
    } catch (const json::exception& e) {
      format_fail(source, "tensor '" + name + "' has a malformed entry: " + e.what());
    }
    // The element count, refused once it needs more bytes than the data section has (which also
    // keeps the product from overflowing).
    size_t elements = std::count(t.shape.begin(), t.shape.end(), 0) ? 0 : 1;
    for (size_t i = 0; i < t.shape.size() && elements > 0; ++i) {
      const auto d = static_cast<uint64_t>(t.shape[i]);
      if (d > data_size / stored.bytes / elements)
        format_fail(source, "tensor '" + name + "' " + shape_string(t.shape) + " needs more than the " +
                                std::to_string(data_size) + " bytes of the data section");
      elements *= d;
    }
    const size_t bytes_needed = elements * stored.bytes;
    if (end < begin || end - begin != bytes_needed)
      format_fail(source, "tensor '" + name + "' " + shape_string(t.shape) + " needs " +
                              std::to_string(bytes_needed) + " bytes but its data_offsets span " +
                              std::to_string(end - begin));
    if (end > data_size)
      format_fail(source, "is truncated: tensor '" + name + "' ends at byte " +
                              std::to_string(end) + " of a " + std::to_string(data_size) +
                              "-byte data section");
    if (bytes_needed > 0 && !ranges.emplace(begin, std::make_pair(end, name)).second)
      format_fail(source, "tensors '" + ranges[begin].second + "' and '" + name + "' overlap (both start at byte " +
                              std::to_string(begin) + ")");
    entries.push_back({name, std::move(t), stored, begin, elements});
  }
  size_t cursor = 0;
  for (const auto& [begin, range] : ranges) {
    if (begin != cursor)
      format_fail(source, "tensor '" + range.second + "' starts at byte " + std::to_string(begin) +
                              ", expected " + std::to_string(cursor) + " (overlap or gap)");
    cursor = range.first;
  }
  if (cursor != data_size)
    format_fail(source, "has " + std::to_string(data_size - cursor) +
                            " trailing bytes after the last tensor");

  std::vector<uint16_t> halves;
  for (Entry& e : entries) {
    HostTensor& t = e.tensor;
    const size_t at = data_start + e.begin;
    if (e.stored.to_float != nullptr) {
      t.f32.resize(e.elements);
      for (size_t i = 0; i < e.elements; i += kHalfBlock) {
        const size_t n = std::min(kHalfBlock, e.elements - i);
        halves.resize(n);
        read(at + 2 * i, 2 * n, halves.data());
        for (size_t k = 0; k < n; ++k) {
          t.f32[i + k] = e.stored.to_float(halves[k]);
          // Another converter's overflow shows as inf: refused here, as writing refuses it.
          if (!std::isfinite(t.f32[i + k]))
            format_fail(source, "tensor '" + e.name + "' element " + std::to_string(i + k) + " is " +
                                    element_string(t.f32[i + k]) + ": weights must be finite");
        }
      }
    } else if (t.dtype == DType::f32) {
      t.f32.resize(e.elements);
      if (e.elements > 0) read(at, 4 * e.elements, t.f32.data());
    } else {
      t.i32.resize(e.elements);
      if (e.elements > 0) read(at, 4 * e.elements, t.i32.data());
    }
    file.tensors_[e.name] = std::move(t);
  }
  return file;
}

void write_safetensors(const std::string& path, const Safetensors& file) {
  const std::string header = file.header_text();
  write_file_atomic(path, file.serialized_size(header),
                    [&](const ByteSink& sink) { file.serialize_to(header, sink); });
}

// A regular file is read tensor by tensor into the parsed vectors; anything else (a pipe) whole.
Safetensors read_safetensors(const std::string& path) {
  struct stat info {};
  if (::stat(path.c_str(), &info) != 0 || !S_ISREG(info.st_mode))
    return Safetensors::parse(read_file(path), path);
  const FileReader reader(path);
  return Safetensors::parse_pieces(
      reader.size(), [&](size_t offset, size_t n, void* dst) { reader.read(offset, n, dst); }, path);
}

}  // namespace coamd::io
