// GIF encoding: what giflib decodes, composited as a viewer does, is exactly the frames given,
// whether frames change a little, not at all or entirely, with and without a free palette slot
// for transparency; the changed-rectangle encoding makes a mostly still animation small.
#include <gtest/gtest.h>

#include <random>

#include "gif_frames.h"
#include "io/gif.h"
#include "runtime/error.h"

namespace coamd::test {
namespace {

std::vector<io::Rgb> grey_palette(int n) {
  std::vector<io::Rgb> p;
  for (int i = 0; i < n; ++i) p.push_back({static_cast<uint8_t>(i), static_cast<uint8_t>(255 - i), 7});
  return p;
}

void expect_round_trip(int palette_size, int width, int height) {
  std::mt19937 rng(::testing::UnitTest::GetInstance()->random_seed() + palette_size);
  std::uniform_int_distribution<int> colour(0, palette_size - 1);
  std::vector<std::vector<uint8_t>> frames;
  std::vector<uint8_t> frame(static_cast<size_t>(width) * height);
  for (auto& v : frame) v = static_cast<uint8_t>(colour(rng));
  for (int f = 0; f < 12; ++f) {
    if (f == 3) {  // a new frame entirely
      for (auto& v : frame) v = static_cast<uint8_t>(colour(rng));
    } else if (f % 4 != 2) {  // a few pixels change (f % 4 == 2: none do)
      std::uniform_int_distribution<size_t> where(0, frame.size() - 1);
      for (int k = 0; k < 1 + f; ++k) frame[where(rng)] = static_cast<uint8_t>(colour(rng));
    }
    frames.push_back(frame);
  }
  io::GifWriter writer(width, height, grey_palette(palette_size), 5);
  for (const auto& f : frames) writer.add_frame(f.data());
  const auto gif = decode_gif(writer.finish());
  ASSERT_EQ(gif.error, "");
  EXPECT_EQ(gif.width, width);
  EXPECT_EQ(gif.height, height);
  ASSERT_EQ(gif.frames.size(), frames.size());
  for (size_t f = 0; f < frames.size(); ++f) {
    EXPECT_EQ(gif.frames[f], frames[f]) << "frame " << f << ", palette of " << palette_size;
    EXPECT_EQ(gif.delays_cs[f], 5);
  }
  EXPECT_EQ(gif.palette[1].Red, 1);
  EXPECT_EQ(gif.palette[1].Green, 254);
}

TEST(GifWriter, DecodesToTheFramesGiven) {
  expect_round_trip(234, 37, 23);  // a slot left for transparency
  expect_round_trip(256, 16, 9);   // a full palette: changed rectangles without transparency
  expect_round_trip(2, 5, 64);
}

TEST(GifWriter, StillFramesCostLittle) {
  std::vector<uint8_t> frame(200 * 100);
  std::mt19937 rng(::testing::UnitTest::GetInstance()->random_seed());
  for (auto& v : frame) v = static_cast<uint8_t>(rng() % 200);
  io::GifWriter one(200, 100, grey_palette(200), 5), many(200, 100, grey_palette(200), 5);
  one.add_frame(frame.data());
  many.add_frame(frame.data());
  for (int f = 0; f < 50; ++f) {
    frame[static_cast<size_t>(rng() % frame.size())] ^= 1;  // one pixel changes per frame
    many.add_frame(frame.data());
  }
  const size_t first = one.finish().size(), all = many.finish().size();
  EXPECT_LT(all, first + 50 * 64) << "each nearly still frame should take a few bytes, not a whole image";
}

TEST(GifWriter, RefusesBadSizesAndPalettes) {
  EXPECT_THROW(io::GifWriter(0, 10, grey_palette(4), 5), Error);
  EXPECT_THROW(io::GifWriter(10, 10, {}, 5), Error);
  EXPECT_THROW(io::GifWriter(10, 10, std::vector<io::Rgb>(257), 5), Error);
  io::GifWriter writer(4, 4, grey_palette(4), 5);
  std::vector<uint8_t> frame(16, 1);
  frame[5] = 4;
  EXPECT_THROW(writer.add_frame(frame.data()), Error);
  frame[5] = 3;
  writer.add_frame(frame.data());
  writer.finish();
  EXPECT_THROW(writer.add_frame(frame.data()), Error);
}

}  // namespace
}  // namespace coamd::test
