// NPY: the header parser on raw bytes, then the file reader (row ranges, both element types) and
// a write / read round trip of what it accepted.
#include <cstring>

#include "data/npy.h"
#include "fuzz_common.h"

using namespace coamd;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string bytes = fuzz::bytes_of(data, size);
  fuzz::accepts([&] { data::parse_npy_header(bytes, "fuzz.npy"); });
  const std::string path = fuzz::scratch_file(bytes, ".npy");
  fuzz::accepts([&] {
    data::NpyFile file(path);
    const auto all = file.read_all<float>();
    fuzz::check(all.size() == file.header().count(), "read_all returns the shape's element count");
    if (file.rows() > 1) {
      const auto tail = file.read_rows<double>(1, file.rows() - 1);
      fuzz::check(tail.size() == all.size() - file.header().row_elements(), "read_rows returns its rows");
    }
    if (file.header().type == data::NpyType::f32) {
      const std::string copy = path + ".copy.npy";
      data::write_npy(copy, all);
      const auto back = data::read_npy<float>(copy);
      fuzz::check(back.shape == all.shape && back.data.size() == all.data.size() &&
                      (all.data.empty() || std::memcmp(back.data.data(), all.data.data(), all.data.size() * 4) == 0),
                  "a written array reads back bit for bit");
    }
  });
  return 0;
}
