#include "data/motion_split.h"

#include <filesystem>

#include "data/bandai.h"
#include "data/humanml3d.h"
#include "runtime/error.h"

namespace coamd::data {

bool is_bandai_dir(const std::string& dir) {
  const std::filesystem::path root(dir);
  return std::filesystem::exists(root / "index.tsv") && std::filesystem::exists(root / "joints.npy");
}

Dataset load_motion_split(const std::string& dir, const std::string& split, int limit,
                          const std::vector<std::string>& held_out_styles) {
  if (is_bandai_dir(dir)) {
    BandaiOptions options;
    options.split = split;
    options.held_out_styles = held_out_styles;
    Dataset d = load_bandai(dir, options).data;
    if (limit > 0 && d.entries.size() > static_cast<size_t>(limit)) d.entries.resize(limit);
    return d;
  }
  require(held_out_styles.empty(), "'" + dir + "' is no Bandai-2 directory: it has no styles to hold out");
  HumanML3DOptions options;
  options.split = split;
  options.limit = limit;
  return load_humanml3d(dir, options);
}

}  // namespace coamd::data
