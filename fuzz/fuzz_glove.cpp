// GloVe text vectors, with and without a set of words to keep.
#include <cmath>

#include "data/glove.h"
#include "fuzz_common.h"

using namespace coamd;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text = fuzz::bytes_of(data, size);
  const std::unordered_set<std::string> keep = {"walk", "the", "a"};
  for (const auto* words : {static_cast<const std::unordered_set<std::string>*>(nullptr), &keep}) {
    data::Glove glove;
    if (!fuzz::accepts([&] { glove = data::parse_glove(text, "fuzz.txt", words); })) continue;
    fuzz::check(glove.dim > 0 && glove.vectors.size() == static_cast<size_t>(glove.size()) * glove.dim,
                "vectors are words x dim");
    for (const auto& [word, row] : glove.index) {
      const float* v = glove.find(word);
      fuzz::check(v != nullptr && std::isfinite(v[0]), "every stored word has a finite vector");
      fuzz::check(!words || words->count(word), "only kept words are stored");
    }
  }
  return 0;
}
