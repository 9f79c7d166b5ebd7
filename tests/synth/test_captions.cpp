// Captions of procedural clips: HumanML3D text format, lemmas and POS tags, determinism, and
// phrases the label extractor can find.
#include <gtest/gtest.h>

#include <set>

#include "data/captions.h"
#include "data/humanml3d.h"
#include "data/labels.h"

namespace coamd::data {
namespace {

std::vector<ActionInstance> every_action() {
  std::vector<ActionInstance> out;
  for (int k = 0; k < kSynthActionCount; ++k)
    for (Side side : {Side::left, Side::right, Side::both}) {
      const auto kind = static_cast<SynthAction>(k);
      if (side == Side::both && !can_use_both(kind)) continue;
      ActionInstance a;
      a.kind = kind;
      a.side = side;
      a.duration = 3;
      a.vary.fill(0.5);
      out.push_back(a);
    }
  return out;
}

TEST(SynthCaptions, VerbForms) {
  EXPECT_EQ(third_person("walk"), "walks");
  EXPECT_EQ(third_person("punch"), "punches");
  EXPECT_EQ(third_person("toss"), "tosses");
  EXPECT_EQ(present_participle("jog"), "jogging");
  EXPECT_EQ(present_participle("wave"), "waving");
  EXPECT_EQ(present_participle("walk"), "walking");
  EXPECT_EQ(present_participle("sit"), "sitting");
}

TEST(SynthCaptions, HumanML3DFormatWithLemmasAndTags) {
  const std::set<std::string> tags = {"VERB", "NOUN", "ADP", "DET", "ADJ", "ADV", "PRON", "CCONJ", "AUX", "NUM", "SCONJ", "INTJ"};
  int n = 0;
  for (const auto& a : every_action())
    for (uint64_t seed = 0; seed < 6; ++seed) {
      const auto captions = make_captions({a}, seed);
      ASSERT_EQ(captions.size(), 3u);
      std::string file;
      for (const auto& c : captions) {
        ASSERT_EQ(c.text.find('#'), std::string::npos);
        ASSERT_GE(c.tokens.size(), 2u) << c.text;
        int verbs = 0;
        for (const auto& w : split_tagged(c.tokens, c.text)) {
          EXPECT_TRUE(tags.count(w.pos)) << w.pos << " in " << c.text;
          if (w.pos == "VERB") {
            ++verbs;
            EXPECT_TRUE(w.word.size() < 4 || w.word.compare(w.word.size() - 3, 3, "ing") != 0) << "lemma " << w.word;
          }
        }
        EXPECT_GE(verbs, 1) << c.text;
        file += c.text + "#";
        for (size_t i = 0; i < c.tokens.size(); ++i) file += (i ? " " : "") + c.tokens[i];
        file += "#0.0#0.0\n";
        ++n;
      }
      std::vector<std::string> skipped;
      const auto parsed = parse_captions(file, "captions", skipped);
      EXPECT_TRUE(skipped.empty()) << skipped.front();
      ASSERT_EQ(parsed.size(), 3u);
      for (size_t i = 0; i < 3; ++i) EXPECT_EQ(parsed[i].caption.tokens, captions[i].tokens);
    }
  EXPECT_GT(n, 300);
}

TEST(SynthCaptions, DeterministicAndVaried) {
  const auto actions = every_action();
  const std::vector<ActionInstance> three = {actions[0], actions[30], actions[12]};
  const auto a = make_captions(three, 11), b = make_captions(three, 11), c = make_captions(three, 12);
  std::set<std::string> texts;
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].text, b[i].text);
    EXPECT_EQ(a[i].tokens, b[i].tokens);
    texts.insert(a[i].text);
    texts.insert(c[i].text);
  }
  EXPECT_GE(texts.size(), 5u) << "captions repeat across seeds";
  // Three actions give at least three verb phrases in every caption.
  for (const auto& cap : a) EXPECT_GE(extract_phrases(split_tagged(cap.tokens, cap.text)).size(), 3u) << cap.text;
}

// The label extractor finds each action's key phrase in most of its captions.
TEST(SynthCaptions, KeyPhraseOfEveryLabelIsUsuallyFound) {
  for (const auto& a : every_action()) {
    for (const auto& label : action_labels(a)) {
      const std::string key = synth_label_key(label);
      int found = 0, total = 0;
      for (uint64_t seed = 0; seed < 20; ++seed)
        for (const auto& c : make_captions({a}, seed)) {
          ++total;
          for (const auto& p : extract_phrases(split_tagged(c.tokens, c.text))) found += phrase_matches(p, key) ? 1 : 0;
        }
      EXPECT_GE(found, total / 2) << label << " (key '" << key << "')";
    }
  }
}

}  // namespace
}  // namespace coamd::data
