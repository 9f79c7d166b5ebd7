// The evaluator's caption input (text/caption_features.h): POS classes with T2M's VIP lists, the
// sos / eos / unk framing and truncation, hashed vectors fixed by the word alone, GloVe rows and
// their round trip through a checkpoint.
#include <gtest/gtest.h>

#include <cmath>

#include "data/glove.h"
#include "io/safetensors.h"
#include "runtime/error.h"
#include "text/caption_features.h"

namespace coamd::test {
namespace {

int hot(const text::CaptionFeatures& f, int b, int t) {
  for (int k = 0; k < text::kPosClasses; ++k)
    if (f.pos[(size_t(b) * f.tokens + t) * text::kPosClasses + k] == 1.0f) return k;
  return -1;
}

TEST(CaptionFeatures, PosClassesFollowTagsAndVipLists) {
  EXPECT_EQ(text::pos_class("person", "NOUN"), 1);
  EXPECT_EQ(text::pos_class("a", "DET"), 2);
  EXPECT_EQ(text::pos_class("left", "ADJ"), 9);    // Loc_VIP overrides the tag
  EXPECT_EQ(text::pos_class("hand", "NOUN"), 10);  // Body_VIP
  EXPECT_EQ(text::pos_class("chair", "NOUN"), 11);
  EXPECT_EQ(text::pos_class("walk", "VERB"), 12);
  EXPECT_EQ(text::pos_class("slowly", "ADV"), 13);
  EXPECT_EQ(text::pos_class("and", "CCONJ"), text::kOtherPos);
}

TEST(CaptionFeatures, FramingPaddingAndTruncation) {
  const text::WordVectors vectors(5);
  const data::Caption tagged{"A person walks left", {"a/DET", "person/NOUN", "walk/VERB", "left/ADV"}};
  const data::Caption raw{"Someone kick, twice.", {}};
  data::Caption long_caption{"long", {}};
  for (int i = 0; i < 30; ++i) long_caption.tokens.push_back("step/VERB");
  const text::CaptionFeatures f = text::caption_features(vectors, {&tagged, &raw, &long_caption});
  ASSERT_EQ(f.tokens, 22);
  EXPECT_EQ(f.lengths, (std::vector<int>{6, 5, 22}));  // sos + words + eos; punctuation dropped
  EXPECT_EQ(f.words.size(), 3u * 22 * 5);
  const std::vector<int> want = {text::kOtherPos, 2, 1, 12, 9, text::kOtherPos, text::kOtherPos};
  for (int t = 0; t < 7; ++t) EXPECT_EQ(hot(f, 0, t), want[size_t(t)]) << t;
  for (int t = 0; t < 22; ++t) EXPECT_EQ(hot(f, 1, t), t == 2 ? 12 : text::kOtherPos) << t;  // untagged: VIP words only
  EXPECT_EQ(hot(f, 2, 20), 0);  // the 20th word; the 21st and later are cut
  EXPECT_EQ(hot(f, 2, 21), text::kOtherPos);
  // The same word has the same vector wherever it is: the padding is "unk", the first token "sos".
  std::vector<float> unk(5), sos(5);
  vectors.write("unk", unk.data());
  vectors.write("sos", sos.data());
  for (int d = 0; d < 5; ++d) {
    EXPECT_EQ(f.words[(0 * 22 + 10) * 5 + d], unk[size_t(d)]);
    EXPECT_EQ(f.words[(1 * 22 + 0) * 5 + d], sos[size_t(d)]);
  }
}

TEST(CaptionFeatures, HashedVectorsAreFixedByTheWordAndDistinct) {
  const text::WordVectors a(300), b(300);
  std::vector<float> walk(300), walk2(300), run(300);
  a.write("walk", walk.data());
  b.write("walk", walk2.data());
  a.write("run", run.data());
  EXPECT_EQ(walk, walk2);
  EXPECT_NE(walk, run);
  double sum = 0, sq = 0;
  for (float v : walk) sum += v, sq += double(v) * v;
  EXPECT_NEAR(sum / 300, 0.0, 0.25);  // N(0, 1): mean within ~4 standard errors
  EXPECT_NEAR(sq / 300, 1.0, 0.35);
}

TEST(CaptionFeatures, GloveRowsRoundTripThroughACheckpoint) {
  const data::Glove glove = data::parse_glove("walk 1 2 3\nrun 4 5 6\nsit 7 8 9\n", "glove.txt");
  const text::WordVectors vectors(glove, {"walk", "run", "dance", "walk"});
  EXPECT_EQ(vectors.dim(), 3);
  EXPECT_EQ(vectors.table_size(), 2);  // "sit" was not asked for, "dance" is not in GloVe
  io::Safetensors file;
  vectors.put(file);
  const text::WordVectors back = text::WordVectors::read(io::Safetensors::parse(file.serialize(), "ckpt"));
  std::vector<float> v(3), dance(3), dance_back(3);
  back.write("run", v.data());
  EXPECT_EQ(v, (std::vector<float>{4, 5, 6}));
  vectors.write("dance", dance.data());
  back.write("dance", dance_back.data());
  EXPECT_EQ(dance, dance_back);  // hashed
  io::Safetensors broken;
  broken.metadata["word_vectors"] = R"({"dim": 3, "words": ["walk"]})";
  EXPECT_THROW(text::WordVectors::read(io::Safetensors::parse(broken.serialize(), "broken")), Error);
}

}  // namespace
}  // namespace coamd::test
