#include "data/class_labels.h"

#include <algorithm>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <set>

#include "data/bandai.h"
#include "data/motion_split.h"
#include "io/atomic_file.h"
#include "io/json_fields.h"
#include "runtime/error.h"

namespace coamd::data {
namespace {

// Assigns each entry the classes of its clip.
EntryClasses by_clip(std::vector<std::string> names, const std::map<std::string, std::vector<int>>& clip_classes,
                     const Dataset& dataset) {
  EntryClasses c;
  c.names = std::move(names);
  for (const Entry& e : dataset.entries) {
    const auto found = clip_classes.find(dataset.clip_ids.at(e.clip));
    c.of_entry.push_back(found == clip_classes.end() ? std::vector<int>{} : found->second);
  }
  return c;
}

}  // namespace

int EntryClasses::labelled() const {
  return static_cast<int>(std::count_if(of_entry.begin(), of_entry.end(), [](const auto& c) { return !c.empty(); }));
}

EntryClasses read_entry_classes(const std::string& path, const Dataset& dataset) {
  using nlohmann::json;
  std::vector<std::string> names;
  std::map<std::string, std::vector<int>> clip_classes;
  try {
    const json j = json::parse(io::read_file(path));
    if (j.is_object() && j.contains("classes") && j.contains("clips")) {  // `coamd labels`
      for (const json& c : j.at("classes")) names.push_back(c.at("name").get<std::string>());
      for (const auto& [id, clip] : j.at("clips").items()) {
        std::vector<int> classes = io::json_field<std::vector<int>>(clip, "labels", "'" + path + "': clip '" + id + "'");
        for (int c : classes)
          if (c < 0 || c >= static_cast<int>(names.size()))
            fail(Status::format_error, "'" + path + "': clip '" + id + "' has class " + std::to_string(c) +
                                           " of " + std::to_string(names.size()));
        clip_classes[id] = std::move(classes);
      }
    } else {  // `coamd synth`: id -> label texts
      std::set<std::string> distinct;
      const auto texts = j.get<std::map<std::string, std::vector<std::string>>>();
      for (const auto& [id, labels] : texts) distinct.insert(labels.begin(), labels.end());
      names.assign(distinct.begin(), distinct.end());
      for (const auto& [id, labels] : texts) {
        std::vector<int>& classes = clip_classes[id];
        for (const std::string& l : labels)
          classes.push_back(static_cast<int>(std::lower_bound(names.begin(), names.end(), l) - names.begin()));
        std::sort(classes.begin(), classes.end());
        classes.erase(std::unique(classes.begin(), classes.end()), classes.end());
      }
    }
  } catch (const json::exception& e) {
    fail(Status::format_error, "'" + path + "' is not a labels file (coamd synth's labels.json or coamd labels' output): " +
                                   e.what());
  }
  require(!names.empty(), "'" + path + "' names no action class");
  return by_clip(std::move(names), clip_classes, dataset);
}

EntryClasses bandai_entry_classes(const std::string& dir, const Dataset& dataset) {
  std::vector<std::string> names;
  for (std::string content : bandai_contents()) {
    std::replace(content.begin(), content.end(), '-', ' ');
    names.push_back(content);
  }
  std::map<std::string, std::vector<int>> clip_classes;
  for (const BandaiClip& clip : read_bandai_index(dir + "/index.tsv")) clip_classes[clip.id] = {clip.content};
  return by_clip(std::move(names), clip_classes, dataset);
}

EntryClasses default_entry_classes(const std::string& dir, const Dataset& dataset) {
  if (is_bandai_dir(dir)) return bandai_entry_classes(dir, dataset);
  const std::filesystem::path root(dir);
  if (std::filesystem::exists(root / "labels.json")) return read_entry_classes((root / "labels.json").string(), dataset);
  EntryClasses none;
  none.of_entry.resize(dataset.entries.size());
  return none;
}

}  // namespace coamd::data
