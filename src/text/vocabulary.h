// Word-level tokenizer and vocabulary of the text encoder (issue 9, the stand-in for CLIP's BPE):
// captions are lower-cased and split into words (letters, digits, apostrophes and hyphens inside a
// word) and single punctuation marks; whitespace separates. Ids 0 and 1 are the padding and the
// unknown-word tokens, so an unseen word is never an error.
#pragma once

#include <cstdint>
#include <ostream>
#include <string>
#include <unordered_map>
#include <vector>

#include "data/glove.h"

namespace coamd::text {

std::vector<std::string> tokenize(const std::string& text);

class Vocabulary {
 public:
  static constexpr int32_t kPad = 0, kUnk = 1;

  Vocabulary();  // only the two special tokens
  // Every word of the captions (sorted), then the words of `glove` (its file order) not already
  // in; either may be empty.
  static Vocabulary build(const std::vector<std::string>& captions, const data::Glove* glove);

  int size() const { return static_cast<int>(words_.size()); }
  const std::string& word(int32_t id) const { return words_.at(static_cast<size_t>(id)); }
  int32_t id(const std::string& word) const;  // kUnk when absent

  // The ids of tokenize(text), at most max_tokens of them: longer texts are truncated and a
  // warning naming the text goes to `warnings` (when not null). A text without a word (empty,
  // or punctuation only) is Status::invalid_argument.
  std::vector<int32_t> encode(const std::string& text, int max_tokens,
                              std::ostream* warnings) const;

  // {"words": [...]} in id order; from_json checks the special tokens (Status::format_error).
  std::string to_json() const;
  static Vocabulary from_json(const std::string& json);
  void save(const std::string& path) const;  // atomically
  static Vocabulary load(const std::string& path);

 private:
  void add(const std::string& word);
  std::vector<std::string> words_;
  std::unordered_map<std::string, int32_t> ids_;
};

}  // namespace coamd::text
