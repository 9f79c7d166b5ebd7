// Action classes of a split's entries, for the recognizer's recognition loss and for evaluating
// recognition: the class texts (class id = index) and the classes of every entry.
#pragma once

#include <string>
#include <vector>

#include "data/dataset.h"

namespace coamd::data {

struct EntryClasses {
  std::vector<std::string> names;          // class id -> its text ("walk forward")
  std::vector<std::vector<int>> of_entry;  // aligned with Dataset::entries; empty: unlabelled
  int labelled() const;                    // entries with at least one class
};

// `path` is a `coamd synth` labels.json (clip id -> label texts; the classes are the distinct
// texts, sorted) or a `coamd labels` file ({"classes": [{"name"}...], "clips": {id: {"labels":
// [class ids]}}}). Clips the file does not list get no class. Status::io_error or format_error
// naming the file.
EntryClasses read_entry_classes(const std::string& path, const Dataset& dataset);

// Bandai-2's content labels (data/bandai.h; "walk-turn-left" reads "walk turn left") of a dataset
// loaded from the Bandai-2 directory `dir`.
EntryClasses bandai_entry_classes(const std::string& dir, const Dataset& dataset);

// The classes of a dataset directory when no file is named: Bandai-2's contents, else
// <dir>/labels.json when it exists, else none (empty names).
EntryClasses default_entry_classes(const std::string& dir, const Dataset& dataset);

}  // namespace coamd::data
