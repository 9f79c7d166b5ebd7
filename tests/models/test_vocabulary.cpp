// text::tokenize and text::Vocabulary: lower-casing and punctuation, unknown words, truncation with
// a warning, words that are no caption, GloVe words, JSON and file round trips, the real GloVe file.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <sstream>

#include "data/glove.h"
#include "runtime/error.h"
#include "text/vocabulary.h"

namespace coamd::test {
namespace {

using text::Vocabulary;

TEST(Vocabulary, TokenizeLowerCasesAndSplitsPunctuation) {
  EXPECT_EQ(text::tokenize("A man walks, then JUMPS!"),
            (std::vector<std::string>{"a", "man", "walks", ",", "then", "jumps", "!"}));
  EXPECT_EQ(text::tokenize("  the person's left-hand waves (twice).\t"),
            (std::vector<std::string>{"the", "person's", "left-hand", "waves", "(", "twice", ")", "."}));
  // An apostrophe or hyphen joins only inside a word.
  EXPECT_EQ(text::tokenize("'walk- -run'"),
            (std::vector<std::string>{"'", "walk", "-", "-", "run", "'"}));
  EXPECT_TRUE(text::tokenize(" \n ").empty());
}

TEST(Vocabulary, UnknownWordsMapToUnkAndLongCaptionsAreTruncatedWithAWarning) {
  const Vocabulary v = Vocabulary::build({"a man walks.", "A woman runs"}, nullptr);
  EXPECT_EQ(v.size(), 2 + 6);  // <pad> <unk> . a man runs walks woman
  EXPECT_EQ(v.word(Vocabulary::kPad), "<pad>");
  EXPECT_EQ(v.word(Vocabulary::kUnk), "<unk>");
  std::ostringstream warnings;
  const auto ids = v.encode("A man swims.", 8, &warnings);
  EXPECT_EQ(ids, (std::vector<int32_t>{v.id("a"), v.id("man"), Vocabulary::kUnk, v.id(".")}));
  EXPECT_TRUE(warnings.str().empty());
  const auto cut = v.encode("a man walks a man walks", 4, &warnings);
  EXPECT_EQ(cut.size(), 4u);
  EXPECT_NE(warnings.str().find("truncated to 4"), std::string::npos) << warnings.str();
  EXPECT_NE(warnings.str().find("a man walks a man walks"), std::string::npos);
  EXPECT_THROW(v.encode("", 4, nullptr), Error);
  EXPECT_THROW(v.encode(" ... ", 4, nullptr), Error);
  EXPECT_THROW(v.encode("walks", 0, nullptr), Error);
}

TEST(Vocabulary, GloveWordsFollowTheCaptionWordsAndRoundTrip) {
  const data::Glove glove = data::parse_glove("the 1 0\nzebra 0 1\nwalks 1 1\n", "glove");
  const Vocabulary v = Vocabulary::build({"Walks the"}, &glove);
  EXPECT_EQ(v.size(), 2 + 3);
  EXPECT_EQ(v.id("the"), 2);
  EXPECT_EQ(v.id("walks"), 3);
  EXPECT_EQ(v.id("zebra"), 4);
  const Vocabulary back = Vocabulary::from_json(v.to_json());
  EXPECT_EQ(back.to_json(), v.to_json());
  const std::string path =
      (std::filesystem::temp_directory_path() / ("coamd_vocab_" + std::to_string(::getpid()) + ".json")).string();
  v.save(path);
  EXPECT_EQ(Vocabulary::load(path).id("zebra"), 4);
  std::filesystem::remove(path);
  EXPECT_THROW(Vocabulary::from_json("{\"words\": [\"a\", \"b\"]}"), Error);
  EXPECT_THROW(Vocabulary::from_json("{\"words\": [\"<pad>\", \"<unk>\", \"a\", \"a\"]}"), Error);
  EXPECT_THROW(Vocabulary::from_json("[1, 2"), Error);
  EXPECT_THROW(Vocabulary::load(path + ".missing"), Error);
}

TEST(Vocabulary, BuildsFromTheSharedGloveFile) {
  const std::string path = std::string(COAMD_SHARED_DIR) + "/data/glove/glove.6B.100d.top40k.txt";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "no GloVe file at " << path;
  // Only the words the captions use are stored; every line is still checked.
  const std::unordered_set<std::string> keep = {"walk", "jumps", "person"};
  const data::Glove glove = data::read_glove(path, &keep);
  EXPECT_EQ(glove.dim, 100);
  const Vocabulary v = Vocabulary::build({"a person walks"}, &glove);
  EXPECT_NE(v.id("walk"), Vocabulary::kUnk);
  EXPECT_NE(v.id("walks"), Vocabulary::kUnk);
  EXPECT_EQ(v.id("qwertyuiop"), Vocabulary::kUnk);
}

}  // namespace
}  // namespace coamd::test
