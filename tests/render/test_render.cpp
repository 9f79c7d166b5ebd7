// Rendering: a GIF that giflib decodes (DGifSlurp, tests/common/gif_frames.h) to one frame per
// motion frame at the stated size and delay, frames that differ, a PNG strip that Cairo reads
// back at K * width by height, and bad motions or options refused before anything is written.
#include <cairo.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <random>
#include <set>

#include "data/animator.h"
#include "gif_frames.h"
#include "io/atomic_file.h"
#include "render/stick_figure.h"
#include "../data/data_test.h"

namespace coamd::test {
namespace {

// The PNG reader's position in the bytes.
struct Reader {
  const std::string* bytes;
  size_t pos = 0;
};

// A clip of the procedural dataset; the seed varies with the test's random seed.
data::Motion some_clip() {
  const auto index = static_cast<uint64_t>(::testing::UnitTest::GetInstance()->random_seed());
  data::SynthOptions options;
  options.max_frames = 80;
  return data::synthesize_clip(11, index, options).motion;
}

render::RenderOptions sized(int width, int height, const std::string& caption) {
  render::RenderOptions options;
  options.width = width;
  options.height = height;
  options.caption = caption;
  return options;
}

TEST(RenderGif, DecodesToOneFramePerMotionFrameAtTheStatedSize) {
  const auto motion = some_clip();
  const auto options = sized(160, 120, "a person walks forward and waves with the left hand");
  const auto gif = decode_gif(render::render_gif(motion, data::smpl22(), options));
  ASSERT_EQ(gif.error, "");
  EXPECT_EQ(gif.width, 160);
  EXPECT_EQ(gif.height, 120);
  ASSERT_EQ(gif.frames.size(), static_cast<size_t>(motion.frames));
  int differing = 0;
  for (size_t i = 0; i < gif.frames.size(); ++i) {
    EXPECT_EQ(gif.delays_cs[i], 5) << "20 fps";
    if (gif.frames[i] != gif.frames[0]) ++differing;
  }
  EXPECT_GE(differing, motion.frames / 2) << "most frames should differ from the first";
  // The figure's colours (left blue, right orange) and the backgrounds' shades are there.
  std::set<int> used(gif.frames[0].begin(), gif.frames[0].end());
  EXPECT_GE(used.size(), 8u);
}

TEST(RenderPng, StripHasKPanelsOfTheStatedSize) {
  const auto motion = some_clip();
  auto options = sized(100, 140, "a person jumps");
  for (const auto camera : {render::CameraMode::follow, render::CameraMode::whole}) {
    options.camera = camera;
    const std::string bytes = render::render_png_strip(motion, data::smpl22(), options, 4);
    Reader reader{&bytes};
    cairo_surface_t* png = cairo_image_surface_create_from_png_stream(
        [](void* closure, unsigned char* out, unsigned int n) {
          auto* r = static_cast<Reader*>(closure);
          if (r->bytes->size() - r->pos < n) return CAIRO_STATUS_READ_ERROR;
          std::memcpy(out, r->bytes->data() + r->pos, n);
          r->pos += n;
          return CAIRO_STATUS_SUCCESS;
        },
        &reader);
    ASSERT_EQ(cairo_surface_status(png), CAIRO_STATUS_SUCCESS);
    EXPECT_EQ(cairo_image_surface_get_width(png), 400);
    EXPECT_EQ(cairo_image_surface_get_height(png), 140);
    // The figure is in the middle of every panel: the central column is not all background.
    const auto* data = cairo_image_surface_get_data(png);
    const int stride = cairo_image_surface_get_stride(png);
    for (int k = 0; k < 4; ++k) {
      std::set<uint32_t> colours;
      for (int y = 0; y < 140; ++y)
        colours.insert(*reinterpret_cast<const uint32_t*>(data + y * stride + 4 * (k * 100 + 50)));
      EXPECT_GE(colours.size(), 4u) << "panel " << k;
    }
    cairo_surface_destroy(png);
  }
}

TEST(Render, BadMotionsAndOptionsAreRefusedAndNothingIsWritten) {
  TempDir dir;
  const auto& s = data::smpl22();
  const auto clip = some_clip();
  auto options = sized(64, 64, "");
  auto render_to = [&](const data::Motion& m, const std::string& path) {
    io::write_file_atomic(path, render::render_gif(m, s, options));
  };
  data::Motion nan = clip;
  nan.at(2, 0)[0] = NAN;
  expect_error([&] { render_to(nan, dir / "a.gif"); }, Status::numeric_error, {"frame 2", "pelvis"});
  data::Motion wrong{clip.frames, 21, std::vector<float>(static_cast<size_t>(clip.frames) * 21 * 3)};
  expect_error([&] { render_to(wrong, dir / "a.gif"); }, Status::invalid_argument, {"21 joints"});
  data::Motion empty{0, 22, {}};
  expect_error([&] { render_to(empty, dir / "a.gif"); }, Status::invalid_argument, {"no frames"});
  expect_error([&] { render_to(clip, dir / "no/such/dir/a.gif"); }, Status::io_error, {"no/such/dir/a.gif"});
  expect_error([&] { render::render_png_strip(clip, s, options, clip.frames + 1); }, Status::invalid_argument,
               {"key frames"});
  expect_error([&] { render::render_png_strip(clip, s, options, 0); }, Status::invalid_argument, {"key frames"});
  options.width = 10;
  expect_error([&] { render_to(clip, dir / "a.gif"); }, Status::invalid_argument, {"image size"});
  expect_error([&] { render::camera_mode_by_name("orbit"); }, Status::invalid_argument, {"orbit"});
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
}

}  // namespace
}  // namespace coamd::test
