// Label and class files: the input's first byte picks the tagged caption lines behind action
// labels (word/POS tokens, phrase extraction, the clustering into classes with a fixed small
// GloVe table) or the Bandai-2 index of action / style classes.
#include "data/bandai.h"
#include "data/humanml3d.h"
#include "data/labels.h"
#include "fuzz_common.h"

using namespace coamd;

namespace {

const data::Glove& small_glove() {
  static const data::Glove glove = data::parse_glove(
      "walk 1 0 0\nforward 0 1 0\nrun 0 0 1\nleft 1 1 0\nhand 0 1 1\nwave 1 0 1\njump 1 1 1\nup 0.5 0 0\n", "small");
  return glove;
}

void tagged_lines(const std::string& text) {
  std::vector<std::string> skipped;
  data::ClipCaptions clip{"c", {}};
  for (const auto& c : data::parse_captions(text, "fuzz.txt", skipped)) {
    if (!fuzz::accepts([&] { clip.lines.push_back(data::split_tagged(c.caption.tokens, "fuzz.txt")); })) continue;
    for (const auto& phrase : data::extract_phrases(clip.lines.back()))
      fuzz::check(!phrase.empty() && data::phrase_matches(phrase, phrase), "a phrase matches itself");
  }
  data::phrase_words({clip});
  fuzz::accepts([&] {
    const auto set = data::build_action_labels({clip}, small_glove(), {2, 1, 5});
    data::action_labels_json(set, {2, 1, 5});
    for (const int label : set.clips[0].labels)
      fuzz::check(label >= 0 && label < static_cast<int>(set.classes.size()), "labels name classes");
  });
}

void bandai_index(const std::string& text) {
  const std::string path = fuzz::scratch_file(text, ".tsv");
  std::vector<data::BandaiClip> clips;
  if (!fuzz::accepts([&] { clips = data::read_bandai_index(path); })) return;
  for (const auto& c : clips) {
    fuzz::check(c.frames >= 1 && c.start >= 0, "a clip has frames and a start");
    fuzz::check(c.content >= 0 && c.content < static_cast<int>(data::bandai_contents().size()) && c.style >= 0 &&
                    c.style < static_cast<int>(data::bandai_styles().size()),
                "labels are known classes");
  }
  for (const char* split : {"train", "test", "all"})
    for (const int i : data::bandai_split(clips, split, {"elderly"}))
      fuzz::check(i >= 0 && i < static_cast<int>(clips.size()), "a split lists rows of the index");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const std::string text = fuzz::bytes_of(data + 1, size - 1);
  if (data[0] % 2 == 0) tagged_lines(text);
  else bandai_index(text);
  return 0;
}
