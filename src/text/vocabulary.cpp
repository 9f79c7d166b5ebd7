#include "text/vocabulary.h"

#include <algorithm>
#include <cctype>
#include <nlohmann/json.hpp>
#include <set>

#include "io/atomic_file.h"
#include "runtime/error.h"

namespace coamd::text {
namespace {

const char* const kPadWord = "<pad>";
const char* const kUnkWord = "<unk>";

bool word_char(unsigned char c) { return std::isalnum(c) || c >= 0x80; }

}  // namespace

std::vector<std::string> tokenize(const std::string& text) {
  std::vector<std::string> tokens;
  std::string word;
  const auto flush = [&] {
    if (!word.empty()) tokens.push_back(word);
    word.clear();
  };
  for (size_t i = 0; i < text.size(); ++i) {
    const auto c = static_cast<unsigned char>(text[i]);
    const bool joins = (c == '\'' || c == '-') && !word.empty() && i + 1 < text.size() &&
                       word_char(static_cast<unsigned char>(text[i + 1]));
    if (word_char(c) || joins) {
      word += static_cast<char>(std::tolower(c));
    } else {
      flush();
      if (!std::isspace(c)) tokens.emplace_back(1, static_cast<char>(c));
    }
  }
  flush();
  return tokens;
}

Vocabulary::Vocabulary() {
  add(kPadWord);
  add(kUnkWord);
}

void Vocabulary::add(const std::string& word) {
  if (ids_.count(word)) return;
  ids_.emplace(word, static_cast<int32_t>(words_.size()));
  words_.push_back(word);
}

Vocabulary Vocabulary::build(const std::vector<std::string>& captions, const data::Glove* glove) {
  Vocabulary v;
  std::set<std::string> caption_words;
  for (const std::string& c : captions)
    for (std::string& t : tokenize(c)) caption_words.insert(std::move(t));
  for (const std::string& w : caption_words) v.add(w);
  if (glove) {
    std::vector<std::pair<int, const std::string*>> rows;
    rows.reserve(glove->index.size());
    for (const auto& [word, row] : glove->index) rows.emplace_back(row, &word);
    std::sort(rows.begin(), rows.end());
    for (const auto& r : rows) v.add(*r.second);
  }
  return v;
}

int32_t Vocabulary::id(const std::string& word) const {
  const auto it = ids_.find(word);
  return it == ids_.end() ? kUnk : it->second;
}

std::vector<int32_t> Vocabulary::encode(const std::string& text, int max_tokens,
                                        std::ostream* warnings) const {
  require(max_tokens > 0, "vocabulary: max_tokens must be positive");
  const std::vector<std::string> tokens = tokenize(text);
  require(std::any_of(tokens.begin(), tokens.end(),
                      [](const std::string& t) { return word_char(static_cast<unsigned char>(t[0])); }),
          "vocabulary: caption '" + text + "' has no words");
  if (static_cast<int>(tokens.size()) > max_tokens && warnings)
    *warnings << "warning: caption '" << text << "' has " << tokens.size()
              << " tokens; truncated to " << max_tokens << "\n";
  const size_t n = std::min(tokens.size(), static_cast<size_t>(max_tokens));
  std::vector<int32_t> ids(n);
  for (size_t i = 0; i < n; ++i) ids[i] = id(tokens[i]);
  return ids;
}

std::string Vocabulary::to_json() const { return nlohmann::json{{"words", words_}}.dump(); }

Vocabulary Vocabulary::from_json(const std::string& json) {
  std::vector<std::string> words;
  try {
    words = nlohmann::json::parse(json).at("words").get<std::vector<std::string>>();
  } catch (const nlohmann::json::exception& e) {
    fail(Status::format_error, std::string("vocabulary JSON: ") + e.what());
  }
  if (words.size() < 2 || words[0] != kPadWord || words[1] != kUnkWord)
    fail(Status::format_error, "vocabulary JSON: the first words must be <pad> and <unk>");
  Vocabulary v;
  for (size_t i = 2; i < words.size(); ++i) {
    if (v.ids_.count(words[i]))
      fail(Status::format_error, "vocabulary JSON: word '" + words[i] + "' appears twice");
    v.add(words[i]);
  }
  return v;
}

void Vocabulary::save(const std::string& path) const { io::write_file_atomic(path, to_json()); }

Vocabulary Vocabulary::load(const std::string& path) {
  try {
    return from_json(io::read_file(path));
  } catch (const Error& e) {
    fail(e.status(), path + ": " + e.what());
  }
}

}  // namespace coamd::text
