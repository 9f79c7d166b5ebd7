// GloVe word vectors in the standard text format: one word per line, followed by its D values,
// separated by single spaces ("walk 0.12 -0.5 ..."; trailing spaces are ignored). D is taken
// from the first line; every line must have it. Errors are Status::format_error naming the file
// and the line.
#pragma once

#include <string>
#include <unordered_map>
#include <unordered_set>
#include <vector>

namespace coamd::data {

struct Glove {
  int dim = 0;
  std::unordered_map<std::string, int> index;  // word -> row of `vectors`
  std::vector<float> vectors;                  // [words, dim]
  // The word's vector, or nullptr when it has none.
  const float* find(const std::string& word) const;
  int size() const { return static_cast<int>(index.size()); }
};

// `keep` (when given) limits the words stored; every line is still checked.
Glove parse_glove(const std::string& text, const std::string& name,
                  const std::unordered_set<std::string>* keep = nullptr);
Glove read_glove(const std::string& path, const std::unordered_set<std::string>* keep = nullptr);

}  // namespace coamd::data
