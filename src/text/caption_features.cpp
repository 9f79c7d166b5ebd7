#include "text/caption_features.h"

#include <array>
#include <cctype>
#include <cmath>
#include <nlohmann/json.hpp>
#include <unordered_set>

#include "io/json_fields.h"
#include "runtime/error.h"
#include "runtime/splitmix.h"
#include "text/vocabulary.h"

namespace coamd::text {
namespace {

// T2M's word lists (Guo et al. 2022, their word vectorizer): classes 9 to 13.
const std::array<std::unordered_set<std::string>, 5>& vip_lists() {
  static const std::array<std::unordered_set<std::string>, 5> lists = {{
      {"left", "right", "clockwise", "counterclockwise", "anticlockwise", "forward", "back", "backward", "up",
       "down", "straight", "curve"},
      {"arm", "chin", "foot", "feet", "face", "hand", "mouth", "leg", "waist", "eye", "knee", "shoulder", "thigh"},
      {"stair", "dumbbell", "chair", "window", "floor", "car", "ball", "handrail", "baseball", "basketball"},
      {"walk", "run", "swing", "pick", "bring", "kick", "put", "squat", "throw", "hop", "dance", "jump", "turn",
       "stumble", "stop", "sit", "lift", "lower", "raise", "wash", "stand", "kneel", "stroll", "rub", "bend",
       "balance", "flap", "jog", "shuffle", "lean", "rotate", "spin", "spread", "climb"},
      {"slowly", "carefully", "fast", "careful", "slow", "quickly", "happy", "angry", "sad", "happily", "angrily",
       "sadly"},
  }};
  return lists;
}

const std::array<const char*, 9> kTags = {"VERB", "NOUN", "DET", "ADP", "NUM", "AUX", "PRON", "ADJ", "ADV"};

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// FNV-1a of the word's bytes, then one SplitMix64 stream per pair of values (Box-Muller):
// fixed arithmetic, the same vectors on every platform.
void hashed_vector(const std::string& word, int dim, float* out) {
  const uint64_t h = fnv1a(word);
  for (int i = 0; i < dim; i += 2) {
    const uint64_t a = splitmix64(h + 2 * uint64_t(i)), b = splitmix64(h + 2 * uint64_t(i) + 1);
    const double u1 = (double(a >> 11) + 1.0) * 0x1.0p-53, u2 = double(b >> 11) * 0x1.0p-53;
    const double r = std::sqrt(-2.0 * std::log(u1)), phi = 2.0 * M_PI * u2;
    out[i] = static_cast<float>(r * std::cos(phi));
    if (i + 1 < dim) out[i + 1] = static_cast<float>(r * std::sin(phi));
  }
}

}  // namespace

int pos_class(const std::string& word, const std::string& tag) {
  for (size_t k = 0; k < vip_lists().size(); ++k)
    if (vip_lists()[k].count(word)) return 9 + static_cast<int>(k);
  for (size_t k = 0; k < kTags.size(); ++k)
    if (tag == kTags[k]) return static_cast<int>(k);
  return kOtherPos;
}

WordVectors::WordVectors(int dim) : dim_(dim) {
  require(dim > 0, "word vectors: the size must be positive, got " + std::to_string(dim));
}

WordVectors::WordVectors(const data::Glove& glove, const std::vector<std::string>& words) : dim_(glove.dim) {
  for (const std::string& w : words) {
    const float* v = glove.find(w);
    if (!v || index_.count(w)) continue;
    index_[w] = static_cast<int>(words_.size());
    words_.push_back(w);
    table_.insert(table_.end(), v, v + dim_);
  }
}

void WordVectors::write(const std::string& word, float* out) const {
  const auto it = index_.find(word);
  if (it == index_.end()) return hashed_vector(word, dim_, out);
  std::copy_n(table_.begin() + size_t(it->second) * dim_, dim_, out);
}

void WordVectors::put(io::Safetensors& file) const {
  file.metadata["word_vectors"] = nlohmann::json{{"dim", dim_}, {"words", words_}}.dump();
  if (!words_.empty()) file.put("word_vectors", {int64_t(words_.size()), dim_}, table_);
}

WordVectors WordVectors::read(const io::Safetensors& file) {
  const std::string where = "'" + file.source() + "': word_vectors";
  WordVectors v;
  try {
    const auto j = nlohmann::json::parse(file.meta("word_vectors"));
    v.dim_ = io::json_field<int>(j, "dim", where);
    v.words_ = io::json_field<std::vector<std::string>>(j, "words", where);
  } catch (const nlohmann::json::exception& e) {
    fail(Status::format_error, where + ": " + e.what());
  }
  if (v.dim_ <= 0) fail(Status::format_error, where + ": size " + std::to_string(v.dim_));
  if (!v.words_.empty()) v.table_ = file.f32("word_vectors", {int64_t(v.words_.size()), v.dim_});
  for (size_t i = 0; i < v.words_.size(); ++i) v.index_[v.words_[i]] = static_cast<int>(i);
  return v;
}

std::vector<std::pair<std::string, std::string>> tagged_words(const data::Caption& caption) {
  std::vector<std::pair<std::string, std::string>> words;
  if (!caption.tokens.empty()) {
    for (const std::string& t : caption.tokens) {
      const size_t slash = t.rfind('/');
      words.emplace_back(lower(t.substr(0, slash)), slash == std::string::npos ? "" : t.substr(slash + 1));
    }
    return words;
  }
  for (const std::string& w : tokenize(caption.text))
    if (std::isalnum(static_cast<unsigned char>(w[0]))) words.emplace_back(lower(w), "");
  return words;
}

CaptionFeatures caption_features(const WordVectors& vectors, const std::vector<const data::Caption*>& captions) {
  CaptionFeatures f;
  const int W = vectors.dim(), T = f.tokens;
  f.words.assign(captions.size() * size_t(T) * W, 0.0f);
  f.pos.assign(captions.size() * size_t(T) * kPosClasses, 0.0f);
  for (size_t b = 0; b < captions.size(); ++b) {
    std::vector<std::pair<std::string, std::string>> words = tagged_words(*captions[b]);
    if (words.size() > size_t(kMaxCaptionWords)) words.resize(kMaxCaptionWords);
    words.insert(words.begin(), {"sos", ""});
    words.emplace_back("eos", "");
    f.lengths.push_back(static_cast<int>(words.size()));
    while (words.size() < size_t(T)) words.emplace_back("unk", "");
    for (int t = 0; t < T; ++t) {
      const auto& [word, tag] = words[size_t(t)];
      const bool special = t == 0 || t >= f.lengths.back() - 1;
      vectors.write(word, f.words.data() + (b * T + t) * W);
      f.pos[(b * T + t) * kPosClasses + (special ? kOtherPos : pos_class(word, tag))] = 1.0f;
    }
  }
  return f;
}

}  // namespace coamd::text
