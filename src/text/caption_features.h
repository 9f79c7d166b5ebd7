// The caption input of the evaluator's text tower (issue 12; model-spec 6.1, T2M's word
// vectorizer): per token a word vector and a one-hot over 15 part-of-speech classes, VERB, NOUN,
// DET, ADP, NUM, AUX, PRON, ADJ, ADV, Loc_VIP, Body_VIP, Obj_VIP, Act_VIP, Desc_VIP, OTHER. A word
// of one of T2M's five "VIP" lists (directions, body parts, objects, actions, manners) takes that
// list's class whatever its tag; another tag is OTHER. A caption is "sos", its first 20 words and
// "eos" (all OTHER), padded to 22 tokens with "unk"/OTHER; its length counts sos and eos.
//
// Word vectors: GloVe rows for the words it has (a table kept with the evaluator, limited to the
// words the training saw), and for every other word (and without GloVe, for all of them, the
// specials included) a fixed pseudo-random N(0, 1) vector derived from the word's bytes alone, so
// that distinct words stay distinguishable and any caption, seen or not, has its features.
#pragma once

#include <string>
#include <unordered_map>
#include <vector>

#include "data/dataset.h"
#include "data/glove.h"
#include "io/safetensors.h"

namespace coamd::text {

inline constexpr int kPosClasses = 15;
inline constexpr int kOtherPos = 14;
inline constexpr int kMaxCaptionWords = 20;
inline constexpr int kCaptionTokens = kMaxCaptionWords + 2;

// The class of a word with its tag ("walk", "VERB"); the word lower-case.
int pos_class(const std::string& word, const std::string& tag);

class WordVectors {
 public:
  explicit WordVectors(int dim = 300);  // hashed vectors only
  // GloVe's rows of `words` (those it has; the others hashed), at GloVe's size.
  WordVectors(const data::Glove& glove, const std::vector<std::string>& words);

  int dim() const { return dim_; }
  int table_size() const { return static_cast<int>(index_.size()); }
  void write(const std::string& word, float* out) const;  // dim() values

  // Checkpoint storage: metadata "word_vectors" ({"dim", "words": [...]}) and, with a table,
  // tensor "word_vectors" [words, dim]. read: Status::format_error naming the file when they
  // disagree.
  void put(io::Safetensors& file) const;
  static WordVectors read(const io::Safetensors& file);

 private:
  int dim_;
  std::vector<std::string> words_;
  std::unordered_map<std::string, int> index_;
  std::vector<float> table_;  // [words, dim]
};

// A caption's (word, tag) pairs: its "word/POS" tokens, or without tokens the words of
// text::tokenize(text) (punctuation dropped) tagged OTHER. Words are lower-cased.
std::vector<std::pair<std::string, std::string>> tagged_words(const data::Caption& caption);

// Row-major batches for models::Evaluator::encode_text: words [B, 22, dim], pos [B, 22, 15].
struct CaptionFeatures {
  int tokens = kCaptionTokens;
  std::vector<float> words, pos;
  std::vector<int> lengths;
};
CaptionFeatures caption_features(const WordVectors& vectors, const std::vector<const data::Caption*>& captions);

}  // namespace coamd::text
