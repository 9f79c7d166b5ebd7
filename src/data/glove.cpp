#include "data/glove.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>

#include "io/atomic_file.h"
#include "runtime/error.h"

namespace coamd::data {

const float* Glove::find(const std::string& word) const {
  const auto it = index.find(word);
  return it == index.end() ? nullptr : vectors.data() + static_cast<size_t>(it->second) * dim;
}

Glove parse_glove(const std::string& text, const std::string& name,
                  const std::unordered_set<std::string>* keep) {
  Glove glove;
  std::vector<float> row;
  size_t pos = 0;
  for (int line = 1; pos < text.size(); ++line) {
    size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    size_t stop = end;
    while (stop > pos && (text[stop - 1] == '\r' || text[stop - 1] == ' ')) --stop;
    auto bad = [&](const std::string& what) {
      fail(Status::format_error, "GloVe file " + name + ", line " + std::to_string(line) + ": " + what);
    };
    const size_t space = text.find(' ', pos);
    if (space == std::string::npos || space >= stop || space == pos) bad("expected a word followed by values");
    const std::string word = text.substr(pos, space - pos);
    row.clear();
    const char* p = text.c_str() + space;
    const char* const last = text.c_str() + stop;
    while (p < last) {
      if (*p != ' ') bad("values must be separated by single spaces");
      if (++p == last || *p == ' ') bad("values must be separated by single spaces");
      char* next = nullptr;
      errno = 0;
      const float v = std::strtof(p, &next);
      if (next == p || next > last || (*next != ' ' && next != last) || errno == ERANGE || !std::isfinite(v))
        bad("value " + std::to_string(row.size() + 1) + " of '" + word + "' is not a finite number");
      row.push_back(v);
      p = next;
    }
    if (glove.dim == 0) {
      if (row.empty()) bad("no values");
      glove.dim = static_cast<int>(row.size());
    } else if (static_cast<int>(row.size()) != glove.dim) {
      bad("'" + word + "' has " + std::to_string(row.size()) + " values, expected " + std::to_string(glove.dim));
    }
    if ((!keep || keep->count(word)) && !glove.index.count(word)) {
      glove.index.emplace(word, glove.size());
      glove.vectors.insert(glove.vectors.end(), row.begin(), row.end());
    }
    pos = end + 1;
  }
  if (glove.dim == 0) fail(Status::format_error, "GloVe file " + name + " has no vectors");
  return glove;
}

Glove read_glove(const std::string& path, const std::unordered_set<std::string>* keep) {
  return parse_glove(io::read_file(path), path, keep);
}

}  // namespace coamd::data
