#include "data/npy.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <limits>
#include <map>

#include "io/atomic_file.h"
#include "runtime/error.h"

#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "the .npy reader assumes a little-endian host"
#endif

namespace coamd::data {
namespace {

constexpr char kMagic[] = "\x93NUMPY";
constexpr size_t kMagicSize = 6;

[[noreturn]] void bad(const std::string& name, const std::string& what) {
  fail(Status::format_error, "'" + name + "' is not a readable .npy file: " + what);
}

// The header is a Python dict literal with string keys and string / bool / int-tuple values.
struct HeaderValue {
  enum Kind { string, boolean, tuple } kind = string;
  std::string text;
  bool flag = false;
  std::vector<int64_t> numbers;
};

class DictParser {
 public:
  DictParser(const std::string& text, const std::string& name) : s_(text), name_(name) {}

  std::map<std::string, HeaderValue> parse() {
    std::map<std::string, HeaderValue> dict;
    expect('{');
    for (;;) {
      skip_space();
      if (peek() == '}') break;
      const std::string key = parse_string();
      expect(':');
      skip_space();
      if (!dict.emplace(key, parse_value()).second) bad(name_, "header repeats key '" + key + "'");
      skip_space();
      if (peek() == ',') {
        ++pos_;
        continue;
      }
      if (peek() != '}') bad(name_, "header dict: expected ',' or '}' at offset " + std::to_string(pos_));
    }
    ++pos_;
    skip_space();
    if (pos_ != s_.size()) bad(name_, "header has text after the dict");
    return dict;
  }

 private:
  char peek() const { return pos_ < s_.size() ? s_[pos_] : '\0'; }
  void skip_space() {
    while (pos_ < s_.size() && std::isspace(static_cast<unsigned char>(s_[pos_]))) ++pos_;
  }
  void expect(char c) {
    skip_space();
    if (peek() != c)
      bad(name_, std::string("header dict: expected '") + c + "' at offset " + std::to_string(pos_));
    ++pos_;
  }
  std::string parse_string() {
    skip_space();
    const char quote = peek();
    if (quote != '\'' && quote != '"') bad(name_, "header dict: expected a quoted key or string");
    const size_t end = s_.find(quote, pos_ + 1);
    if (end == std::string::npos) bad(name_, "header dict: unterminated string");
    std::string text = s_.substr(pos_ + 1, end - pos_ - 1);
    pos_ = end + 1;
    return text;
  }
  HeaderValue parse_value() {
    HeaderValue value;
    const char c = peek();
    if (c == '\'' || c == '"') {
      value.text = parse_string();
    } else if (s_.compare(pos_, 4, "True") == 0 || s_.compare(pos_, 5, "False") == 0) {
      value.kind = HeaderValue::boolean;
      value.flag = s_[pos_] == 'T';
      pos_ += value.flag ? 4 : 5;
    } else if (c == '(') {
      value.kind = HeaderValue::tuple;
      ++pos_;
      for (;;) {
        skip_space();
        if (peek() == ')') break;
        if (!std::isdigit(static_cast<unsigned char>(peek())))
          bad(name_, "shape must be a tuple of non-negative integers");
        int64_t number = 0;
        while (std::isdigit(static_cast<unsigned char>(peek()))) {
          if (number > (std::numeric_limits<int64_t>::max() - 9) / 10) bad(name_, "shape is too large");
          number = number * 10 + (s_[pos_++] - '0');
        }
        value.numbers.push_back(number);
        skip_space();
        if (peek() == ',') ++pos_;
        else if (peek() != ')') bad(name_, "shape tuple: expected ',' or ')'");
      }
      ++pos_;
    } else {
      bad(name_, "unsupported header value at offset " + std::to_string(pos_) +
                     " (structured dtypes are not supported)");
    }
    return value;
  }

  const std::string& s_;
  const std::string& name_;
  size_t pos_ = 0;
};

uint32_t read_le(const std::string& bytes, size_t at, int size) {
  uint32_t value = 0;
  for (int i = size - 1; i >= 0; --i) value = (value << 8) | static_cast<unsigned char>(bytes[at + i]);
  return value;
}

NpyType parse_descr(const std::string& descr, const std::string& name) {
  if (descr == "<f4") return NpyType::f32;
  if (descr == "<f8") return NpyType::f64;
  if (descr.find('O') != std::string::npos) bad(name, "object arrays (dtype '" + descr + "') are not supported");
  if (!descr.empty() && descr[0] == '>')
    bad(name, "big-endian dtype '" + descr + "' is not supported (only '<f4' and '<f8')");
  bad(name, "unsupported dtype '" + descr + "' (only little-endian float32 '<f4' and float64 '<f8')");
}

template <class T>
void write_any(const std::string& path, const T* data, const std::vector<int64_t>& shape, const char* descr) {
  int64_t count = 1;
  std::string dims;
  for (const int64_t d : shape) {
    require(d >= 0, "write_npy('" + path + "'): negative dimension in the shape");
    count *= d;
    dims += std::to_string(d) + ", ";
  }
  if (shape.size() == 1) dims.pop_back();  // "(5,)"
  else if (!shape.empty()) dims.resize(dims.size() - 2);
  std::string header = std::string("{'descr': '") + descr + "', 'fortran_order': False, 'shape': (" + dims + "), }";
  // Pad with spaces and a final newline so the data starts on a 64-byte boundary.
  // Version 1.0 stores the padded header length in 16 bits; padding adds at most 64 bytes.
  const bool v2 = header.size() + 64 > 65535;
  const size_t prefix = kMagicSize + 2 + (v2 ? 4 : 2);
  header.append((64 - (prefix + header.size() + 1) % 64) % 64, ' ');
  header += '\n';
  std::string bytes(kMagic, kMagicSize);
  bytes += static_cast<char>(v2 ? 2 : 1);
  bytes += '\0';
  for (size_t i = 0; i < (v2 ? 4u : 2u); ++i) bytes += static_cast<char>((header.size() >> (8 * i)) & 0xff);
  bytes += header;
  bytes.append(reinterpret_cast<const char*>(data), static_cast<size_t>(count) * sizeof(T));
  io::write_file_atomic(path, bytes);
}

}  // namespace

int64_t NpyHeader::count() const {
  int64_t n = 1;
  for (const int64_t d : shape) n *= d;
  return n;
}

int64_t NpyHeader::row_elements() const {
  int64_t n = 1;
  for (size_t i = 1; i < shape.size(); ++i) n *= shape[i];
  return n;
}

NpyHeader parse_npy_header(const std::string& bytes, const std::string& name) {
  if (bytes.size() < kMagicSize + 2 || bytes.compare(0, kMagicSize, kMagic, kMagicSize) != 0)
    bad(name, "bad magic (expected \\x93NUMPY)");
  const int major = static_cast<unsigned char>(bytes[kMagicSize]);
  if (major < 1 || major > 3) bad(name, "unsupported format version " + std::to_string(major));
  const int len_size = major == 1 ? 2 : 4;
  const size_t prefix = kMagicSize + 2 + len_size;
  if (bytes.size() < prefix) bad(name, "truncated header");
  const size_t header_len = read_le(bytes, kMagicSize + 2, len_size);
  if (bytes.size() < prefix + header_len) bad(name, "truncated header");
  const auto dict = DictParser(bytes.substr(prefix, header_len), name).parse();

  for (const auto& entry : dict)
    if (entry.first != "descr" && entry.first != "fortran_order" && entry.first != "shape")
      bad(name, "unexpected header key '" + entry.first + "'");
  const auto descr = dict.find("descr");
  const auto order = dict.find("fortran_order");
  const auto shape = dict.find("shape");
  if (descr == dict.end() || order == dict.end() || shape == dict.end())
    bad(name, "header lacks one of 'descr', 'fortran_order', 'shape'");
  if (descr->second.kind != HeaderValue::string) bad(name, "'descr' is not a string");
  if (order->second.kind != HeaderValue::boolean) bad(name, "'fortran_order' is not True/False");
  if (shape->second.kind != HeaderValue::tuple) bad(name, "'shape' is not a tuple");

  NpyHeader header;
  header.type = parse_descr(descr->second.text, name);
  if (order->second.flag) bad(name, "Fortran-order arrays are not supported (save with C order)");
  header.shape = shape->second.numbers;
  // Every product of dimensions (the count, a row's elements) must fit in bytes: a zero dimension
  // does not excuse the others, since row_elements() skips axis 0.
  int64_t product = 1;
  for (const int64_t d : header.shape) {
    if (d == 0) continue;
    if (product > std::numeric_limits<int64_t>::max() / 8 / d) bad(name, "shape is too large");
    product *= d;
  }
  header.data_offset = static_cast<int64_t>(prefix + header_len);
  return header;
}

NpyFile::NpyFile(const std::string& path) : path_(path), in_(path, std::ios::binary) {
  if (!in_) fail(Status::io_error, "cannot open '" + path + "': " + std::strerror(errno));
  in_.seekg(0, std::ios::end);
  const int64_t file_size = in_.tellg();
  // The header is at most a few KiB in practice; read enough for any version 1.0 header first.
  std::string head(static_cast<size_t>(std::min<int64_t>(file_size, 65536 + 10)), '\0');
  in_.seekg(0);
  in_.read(&head[0], static_cast<std::streamsize>(head.size()));
  if (!in_) fail(Status::io_error, "cannot read '" + path + "'");
  if (head.size() >= 12 && head[kMagicSize] != 1 && head.compare(0, kMagicSize, kMagic, kMagicSize) == 0) {
    const size_t needed = 12 + read_le(head, 8, 4);
    if (needed > head.size() && static_cast<int64_t>(needed) <= file_size) {
      head.resize(needed);
      in_.seekg(0);
      in_.read(&head[0], static_cast<std::streamsize>(needed));
    }
  }
  header_ = parse_npy_header(head, path);
  const int64_t needed = header_.count() * header_.item_size();
  const int64_t present = file_size - header_.data_offset;
  if (present < needed)
    bad(path, "truncated data: the shape needs " + std::to_string(needed) + " bytes, the file has " +
                  std::to_string(present));
}

template <class T>
Array<T> NpyFile::read_rows(int64_t first, int64_t count) {
  if (first < 0 || count < 0 || first > rows() || count > rows() - first) {
    int64_t end = 0;  // first + count may overflow (UBSan)
    const std::string last = __builtin_add_overflow(first, count, &end) ? "beyond int64" : std::to_string(end);
    fail(Status::invalid_argument, "'" + path_ + "': rows [" + std::to_string(first) + ", " + last +
                                       ") are outside [0, " + std::to_string(rows()) + ")");
  }
  Array<T> array;
  array.shape = header_.shape;
  if (!array.shape.empty()) array.shape[0] = count;
  const int64_t n = count * header_.row_elements();
  array.data.resize(static_cast<size_t>(n));
  const int item = header_.item_size();
  in_.clear();
  in_.seekg(header_.data_offset + first * header_.row_elements() * item);
  if (static_cast<int>(sizeof(T)) == item) {
    in_.read(reinterpret_cast<char*>(array.data.data()), n * item);
  } else {
    std::vector<char> raw(static_cast<size_t>(n * item));
    in_.read(raw.data(), n * item);
    for (int64_t i = 0; i < n; ++i) {
      if (header_.type == NpyType::f32) {
        float v;
        std::memcpy(&v, raw.data() + i * 4, 4);
        array.data[i] = static_cast<T>(v);
      } else {
        double v;
        std::memcpy(&v, raw.data() + i * 8, 8);
        array.data[i] = static_cast<T>(v);
      }
    }
  }
  if (!in_) fail(Status::io_error, "cannot read the data of '" + path_ + "'");
  return array;
}

template Array<float> NpyFile::read_rows<float>(int64_t, int64_t);
template Array<double> NpyFile::read_rows<double>(int64_t, int64_t);

void write_npy(const std::string& path, const float* data, const std::vector<int64_t>& shape) {
  write_any(path, data, shape, "<f4");
}

void write_npy(const std::string& path, const double* data, const std::vector<int64_t>& shape) {
  write_any(path, data, shape, "<f8");
}

}  // namespace coamd::data
