// NumPy .npy files: little-endian float32/float64 arrays in C order, any shape, format versions
// 1.0, 2.0 and 3.0. Reads convert to the requested element type (float or double); NpyFile reads
// a range of rows (along axis 0) without loading the whole file, for large files such as
// bandai2/joints.npy. Writes are atomic (temp file + rename). Every malformed file is a
// Status::format_error naming the file and what was wrong; unreadable files are Status::io_error.
#pragma once

#include <cstdint>
#include <fstream>
#include <string>
#include <vector>

namespace coamd::data {

enum class NpyType { f32, f64 };

// A dense C-order array.
template <class T>
struct Array {
  std::vector<int64_t> shape;
  std::vector<T> data;
  int64_t size() const { return static_cast<int64_t>(data.size()); }
};
using ArrayF = Array<float>;
using ArrayD = Array<double>;

struct NpyHeader {
  NpyType type = NpyType::f32;
  std::vector<int64_t> shape;
  int64_t data_offset = 0;  // bytes from the start of the file to the first element
  int item_size() const { return type == NpyType::f32 ? 4 : 8; }
  int64_t count() const;         // product of the shape (1 for a 0-d array)
  int64_t row_elements() const;  // elements per index of axis 0
};

// Parses the header of bytes that start with the .npy magic; `name` is used in error messages.
NpyHeader parse_npy_header(const std::string& bytes, const std::string& name);

// An open .npy file whose header has been checked, including that the data is complete.
class NpyFile {
 public:
  explicit NpyFile(const std::string& path);
  const NpyHeader& header() const { return header_; }
  int64_t rows() const { return header_.shape.empty() ? 1 : header_.shape[0]; }
  // Rows [first, first + count) along axis 0; shape is {count, shape[1:]...}.
  template <class T>
  Array<T> read_rows(int64_t first, int64_t count);
  template <class T>
  Array<T> read_all() { return read_rows<T>(0, rows()); }

 private:
  std::string path_;
  std::ifstream in_;
  NpyHeader header_;
};

template <class T = float>
Array<T> read_npy(const std::string& path) {
  return NpyFile(path).read_all<T>();
}
template <class T = float>
Array<T> read_npy_rows(const std::string& path, int64_t first, int64_t count) {
  return NpyFile(path).read_rows<T>(first, count);
}

// Writes '<f4' (float) or '<f8' (double) data of the given shape, version 1.0 (2.0 when the header
// needs it), atomically. data must hold the product of shape elements.
void write_npy(const std::string& path, const float* data, const std::vector<int64_t>& shape);
void write_npy(const std::string& path, const double* data, const std::vector<int64_t>& shape);
template <class T>
void write_npy(const std::string& path, const Array<T>& array) {
  write_npy(path, array.data.data(), array.shape);
}

}  // namespace coamd::data
