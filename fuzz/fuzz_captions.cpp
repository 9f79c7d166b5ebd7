// HumanML3D texts files ("<caption>#<word/POS ...>#<start>#<end>" lines) and the loader that
// reads them beside a clip, with the input as the caption file of a one-clip dataset.
#include <cmath>
#include <filesystem>

#include "data/files.h"
#include "data/humanml3d.h"
#include "data/npy.h"
#include "fuzz_common.h"
#include "io/atomic_file.h"

using namespace coamd;

namespace {

// A one-clip dataset in a per-process directory; the fuzzer rewrites only texts/c.txt.
std::string dataset_dir() {
  static const std::string dir = [] {
    const std::string d = fuzz::scratch_file("", ".dataset");
    std::filesystem::remove(d);
    data::Motion motion{60, 22, std::vector<float>(60 * 22 * 3, 0.5f)};
    data::write_humanml3d_clip(d, "c", motion, {});
    data::add_to_split(d, "train", "c");
    data::make_dirs(d + "/texts");
    return d;
  }();
  return dir;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text = fuzz::bytes_of(data, size);
  std::vector<std::string> skipped;
  const auto captions = data::parse_captions(text, "fuzz.txt", skipped);
  for (const auto& c : captions) {
    fuzz::check(!c.caption.text.empty() && c.line >= 1, "a caption has text and a line");
    fuzz::check(std::isfinite(c.start) && std::isfinite(c.end) && c.start >= 0 && c.end >= 0,
                "start and end are finite and non-negative");
  }
  const std::string dir = dataset_dir();
  io::write_file_atomic(dir + "/texts/c.txt", text);
  fuzz::accepts([&] {
    const auto set = data::load_humanml3d(dir);
    for (const auto& e : set.entries)
      fuzz::check(e.start >= 0 && e.frames >= 0 && e.start + e.frames <= set.clips[e.clip].frames,
                  "an entry lies inside its clip");
  });
  return 0;
}
