// Action-label extraction: verb phrases from word/POS lines, the GloVe reader and its errors,
// balanced k-means sizes, the label set and its JSON, and agreement on procedural captions.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <random>
#include <sstream>

#include "../data/data_test.h"
#include "data/captions.h"
#include "data/glove.h"
#include "data/kmeans.h"
#include "data/labels.h"
#include "runtime/error.h"

namespace coamd::data {
namespace {

std::vector<TaggedWord> tagged(const std::string& line) {
  std::istringstream in(line);
  std::vector<std::string> tokens;
  for (std::string t; in >> t;) tokens.push_back(t);
  return split_tagged(tokens, "test");
}

TEST(SynthLabels, PhrasesFromHandmadeLines) {
  using V = std::vector<std::string>;
  EXPECT_EQ(extract_phrases(tagged("a/DET person/NOUN walk/VERB forward/ADV then/ADV wave/VERB with/ADP the/DET left/ADJ hand/NOUN")),
            (V{"walk forward", "wave left hand"}));
  EXPECT_EQ(extract_phrases(tagged("the/DET person/NOUN pick/VERB something/PRON up/ADP and/CCONJ put/VERB it/PRON down/ADP")),
            (V{"pick up", "put down"}));
  EXPECT_EQ(extract_phrases(tagged("a/DET person/NOUN start/VERB to/PART walk/VERB backwards/ADV slowly/ADV")),
            (V{"walk backward"}));
  EXPECT_EQ(extract_phrases(tagged("someone/PRON is/AUX turn/VERB around/ADV to/ADP the/DET left/NOUN twice/ADV")),
            (V{"turn around left"}));
  EXPECT_EQ(extract_phrases(tagged("he/PRON jog/VERB in/ADP a/DET counterclockwise/ADJ circle/NOUN")),
            (V{"jog counterclockwise circle"}));
  EXPECT_EQ(extract_phrases(tagged("person/NOUN raise/VERB both/DET arms/NOUN above/ADP head/NOUN and/CCONJ hold/VERB")),
            (V{"raise both arm head", "hold"}));
  EXPECT_EQ(extract_phrases(tagged("a/DET man/NOUN kick/VERB something/PRON or/CCONJ someone/PRON with/ADP his/DET left/ADJ leg/NOUN")),
            (V{"kick left leg"}));
  EXPECT_EQ(extract_phrases(tagged("he/PRON jog/VERB or/CCONJ run/VERB forward/ADV")), (V{"jog", "run forward"}));
  EXPECT_EQ(extract_phrases(tagged("Person/NOUN SIT/VERB")), (V{"sit"}));
  EXPECT_TRUE(extract_phrases(tagged("a/DET man/NOUN")).empty());
  test::expect_error([] { tagged("a/DET walk"); }, Status::format_error, {"test", "'walk'"});
  // fuzz_labels found a tab for a word: its phrase did not match itself.
  for (const char* token : {"\t/VERB", "wa\vlk/VERB", "\r/NOUN"})
    test::expect_error([&] { split_tagged({token}, "test"); }, Status::format_error, {"test", "white space"});
}

TEST(SynthLabels, PhraseMatching) {
  EXPECT_TRUE(phrase_matches("kick left leg", "kick"));
  EXPECT_TRUE(phrase_matches("walk forward", "walk forward"));
  EXPECT_FALSE(phrase_matches("walk", "walk forward"));
  EXPECT_FALSE(phrase_matches("walk backward", "walk forward"));
  EXPECT_FALSE(phrase_matches("stand up", "pick up"));
  EXPECT_TRUE(phrase_matches("wave left hand head", "wave left hand"));
}

TEST(SynthLabels, GloveReaderAndErrorsNameTheLine) {
  const Glove g = parse_glove("walk 1 0 0\nrun 0 1 0\r\njump 0 0 -1.5e0\n", "mem");
  EXPECT_EQ(g.dim, 3);
  EXPECT_EQ(g.size(), 3);
  ASSERT_NE(g.find("jump"), nullptr);
  EXPECT_EQ(g.find("jump")[2], -1.5f);
  EXPECT_EQ(g.find("hop"), nullptr);
  const std::unordered_set<std::string> keep = {"run"};
  EXPECT_EQ(parse_glove("walk 1 0 0\nrun 0 1 0\n", "mem", &keep).size(), 1);
  test::expect_error([] { parse_glove("walk 1 0 0\nrun 0 1\n", "g.txt"); }, Status::format_error,
                     {"g.txt", "line 2", "'run' has 2 values, expected 3"});
  test::expect_error([] { parse_glove("walk 1 0 0\nrun 0 x 1\n", "g.txt"); }, Status::format_error,
                     {"line 2", "value 2"});
  test::expect_error([] { parse_glove("walk 1 0 0\n\njump 1 1 1\n", "g.txt"); }, Status::format_error, {"line 2"});
  test::expect_error([] { parse_glove("walk 1  0\n", "g.txt"); }, Status::format_error, {"line 1"});
  test::expect_error([] { parse_glove("walk 1 0 0\nkeep 1 0 nan\n", "g.txt"); }, Status::format_error, {"line 2"});
  test::expect_error([] { parse_glove("", "g.txt"); }, Status::format_error, {"no vectors"});
  test::expect_error([] { read_glove("/nonexistent/glove.txt"); }, Status::io_error, {"/nonexistent/glove.txt"});
}

TEST(SynthLabels, RealGloveFileLoads) {
  COAMD_REQUIRE_SHARED(path, "data/glove/glove.6B.100d.top40k.txt");
  const std::unordered_set<std::string> keep = {"walk", "wave", "counterclockwise", "a"};
  const Glove g = read_glove(path, &keep);
  EXPECT_EQ(g.dim, 100);
  EXPECT_NE(g.find("walk"), nullptr);
  EXPECT_NE(g.find("counterclockwise"), nullptr);
  EXPECT_EQ(g.find("a"), nullptr) << "the file lacks one-letter words";
}

TEST(SynthLabels, BalancedKMeansSizesWithinOneOfNOverK) {
  std::mt19937_64 rng(42);
  std::normal_distribution<float> normal;
  for (const auto& [n, k] : std::vector<std::pair<int, int>>{{10, 3}, {100, 7}, {64, 8}, {31, 30}, {17, 1}, {5, 5}, {203, 12}}) {
    const int d = 4;
    std::vector<float> x(static_cast<size_t>(n) * d);
    // Uneven blobs: most points near one centre, so plain k-means would be very unbalanced.
    for (int i = 0; i < n; ++i)
      for (int c = 0; c < d; ++c) x[i * d + c] = normal(rng) * 0.1f + (i % 5 == 0 ? 3.0f * c : 0.0f);
    const auto r = balanced_kmeans(x, n, d, k, 9);
    std::vector<int> size(k, 0);
    for (int a : r.assignment) {
      ASSERT_GE(a, 0);
      ASSERT_LT(a, k);
      ++size[a];
    }
    int large = 0;
    for (int s : size) {
      EXPECT_TRUE(s == n / k || s == n / k + 1) << "n " << n << " k " << k << " size " << s;
      large += s == n / k + 1;
    }
    EXPECT_EQ(large, n % k) << "n " << n << " k " << k;
    EXPECT_EQ(balanced_kmeans(x, n, d, k, 9).assignment, r.assignment) << "deterministic by seed";
  }
  test::expect_error([] { balanced_kmeans(std::vector<float>(6), 3, 2, 4, 0); }, Status::invalid_argument, {"k = 4"});
}

TEST(SynthLabels, BalancedKMeansRecoversSeparatedEqualBlobs) {
  const int n = 30, d = 2;
  std::vector<float> x;
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<float> jitter(-0.1f, 0.1f);
  for (int i = 0; i < n; ++i) {
    x.push_back(10.0f * (i % 3) + jitter(rng));
    x.push_back(-5.0f * (i % 3) + jitter(rng));
  }
  const auto r = balanced_kmeans(x, n, d, 3, 4);
  for (int i = 3; i < n; ++i) EXPECT_EQ(r.assignment[i], r.assignment[i % 3]) << i;
  EXPECT_NE(r.assignment[0], r.assignment[1]);
  EXPECT_NE(r.assignment[1], r.assignment[2]);
  EXPECT_LT(r.inertia, n * 0.02);
}

// A tiny vocabulary where walk/stroll, wave/greet and jump/leap are near each other.
Glove toy_glove() {
  return parse_glove(
      "walk 1 0 0 0\nstroll 0.9 0.1 0 0\nforward 0.5 0 0.5 0\nwave 0 1 0 0\ngreet 0.1 0.9 0 0\n"
      "left 0 0.5 0 0.5\nhand 0 0.6 0.2 0.2\njump 0 0 1 0\nleap 0 0.1 0.9 0\nup 0 0 0.7 0.3\n",
      "toy");
}

std::vector<ClipCaptions> toy_clips() {
  return {{"c0", {tagged("a/DET person/NOUN walk/VERB forward/ADV then/ADV wave/VERB left/ADJ hand/NOUN"),
                  tagged("someone/PRON stroll/VERB forward/ADV")}},
          {"c1", {tagged("a/DET person/NOUN jump/VERB up/ADP"), tagged("a/DET man/NOUN leap/VERB")}},
          {"c2", {tagged("person/NOUN walk/VERB forward/ADV"), tagged("person/NOUN greet/VERB and/CCONJ jump/VERB")}},
          {"c3", {tagged("person/NOUN zorb/VERB")}}};
}

TEST(SynthLabels, LabelSetClassesGroupsAndJson) {
  const auto clips = toy_clips();
  LabelOptions options;
  options.classes = 3;
  options.seed = 5;
  const ActionLabelSet set = build_action_labels(clips, toy_glove(), options);
  // Phrases: walk forward x2, stroll forward, wave left hand, jump up, leap, greet, jump; zorb has no vector.
  EXPECT_EQ(set.phrases, 7);
  EXPECT_EQ(set.unembedded, std::vector<std::string>{"zorb"});
  ASSERT_EQ(set.classes.size(), 3u);
  size_t members = 0;
  for (const auto& c : set.classes) {
    EXPECT_GE(c.phrases.size(), 2u);
    EXPECT_LE(c.phrases.size(), 3u);
    EXPECT_EQ(c.name, c.phrases.front());
    members += c.phrases.size();
  }
  EXPECT_EQ(members, 7u);
  for (size_t c = 1; c < set.classes.size(); ++c) EXPECT_GE(set.classes[c - 1].frequency, set.classes[c].frequency);
  EXPECT_EQ(set.classes[0].group, "head");
  EXPECT_EQ(set.classes[1].group, "medium");
  EXPECT_EQ(set.classes[2].group, "tail");
  ASSERT_EQ(set.clips.size(), 4u);
  EXPECT_EQ(set.clips[0].line_labels.size(), 2u);
  EXPECT_EQ(set.clips[0].line_phrases[0], (std::vector<std::string>{"walk forward", "wave left hand"}));
  EXPECT_TRUE(set.clips[3].labels.empty());
  // The walking phrases share a class, named by the most frequent of them.
  int walk_class = -1;
  for (size_t c = 0; c < set.classes.size(); ++c)
    for (const auto& p : set.classes[c].phrases)
      if (p == "walk forward") walk_class = static_cast<int>(c);
  ASSERT_GE(walk_class, 0);
  EXPECT_EQ(set.classes[walk_class].name, "walk forward");
  EXPECT_EQ(set.clips[2].line_labels[0], std::vector<int>{walk_class});

  const auto json = nlohmann::json::parse(action_labels_json(set, options));
  EXPECT_EQ(json["classes"].size(), 3u);
  EXPECT_EQ(json["clips"]["c0"]["annotations"].size(), 2u);
  EXPECT_EQ(json["clips"]["c0"]["labels"].get<std::vector<int>>(), set.clips[0].labels);
  EXPECT_EQ(json["clips"]["c0"]["annotations"][0]["processed_label_text"][1], "wave left hand");
  EXPECT_EQ(action_labels_json(build_action_labels(clips, toy_glove(), options), options), action_labels_json(set, options));

  options.classes = 8;
  test::expect_error([&] { build_action_labels(clips, toy_glove(), options); }, Status::invalid_argument,
                     {"7 distinct phrases", "8 classes"});
}

// The whole extractor on procedural captions against their ground truth.
TEST(SynthLabels, AgreementWithGroundTruthOnProceduralCaptions) {
  COAMD_REQUIRE_SHARED(path, "data/glove/glove.6B.100d.top40k.txt");
  std::vector<ClipCaptions> clips;
  std::map<std::string, std::vector<std::string>> truth;
  for (int i = 0; i < 400; ++i) {
    const SynthClip clip = synthesize_clip(3, i, SynthOptions{40, 196});
    ClipCaptions c{std::to_string(i), {}};
    for (const auto& cap : make_captions(clip.actions, clip_seed(3, i) + 1)) c.lines.push_back(split_tagged(cap.tokens, cap.text));
    clips.push_back(c);
    for (const auto& a : clip.actions)
      for (const auto& l : action_labels(a)) truth[c.id].push_back(l);
  }
  const auto words = phrase_words(clips);
  const Glove glove = read_glove(path, &words);
  LabelOptions options;
  options.classes = 40;
  const auto set = build_action_labels(clips, glove, options);
  const auto a = label_agreement(set, truth, synth_label_key);
  std::printf("400 clips, K = 40: recall %.3f, precision %.3f, phrase recall %.3f\n", a.recall, a.precision, a.phrase_recall);
  EXPECT_EQ(a.clips, 400);
  EXPECT_GT(a.phrase_recall, 0.9);
  EXPECT_GT(a.recall, 0.6);
  EXPECT_GT(a.precision, 0.35);
}

}  // namespace
}  // namespace coamd::data
