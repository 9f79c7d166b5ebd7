#include "io/gif.h"

#include <gif_lib.h>

#include <algorithm>

#include "runtime/error.h"

namespace coamd::io {

int GifWriter::append(GifFileType* gif, const uint8_t* data, int length) {
  static_cast<GifWriter*>(gif->UserData)->bytes_.append(reinterpret_cast<const char*>(data), length);
  return length;
}

void GifWriter::gif_fail(const char* call, int code) const {
  fail(Status::internal, std::string("GIF encoding: ") + call + " failed at frame " + std::to_string(frames_) +
                             ": " + (GifErrorString(code) ? GifErrorString(code) : "unknown error"));
}

GifWriter::GifWriter(int width, int height, const std::vector<Rgb>& palette, int delay_cs)
    : width_(width), height_(height), delay_cs_(delay_cs), palette_size_(static_cast<int>(palette.size())) {
  require(width > 0 && height > 0 && width <= 65535 && height <= 65535,
          "GIF: the image must be 1..65535 pixels wide and high, not " + std::to_string(width) + "x" +
              std::to_string(height));
  require(!palette.empty() && palette.size() <= 256,
          "GIF: the palette must have 1..256 colours, not " + std::to_string(palette.size()));
  require(delay_cs >= 0 && delay_cs <= 65535, "GIF: the frame delay must be 0..65535 cs");
  colours_ = 2;  // GIF colour tables have a power-of-two size
  while (colours_ < static_cast<int>(palette.size()) + 1 && colours_ < 256) colours_ *= 2;
  if (static_cast<int>(palette.size()) < colours_) transparent_ = static_cast<int>(palette.size());
  int code = 0;
  gif_ = EGifOpen(this, &GifWriter::append, &code);
  if (!gif_) gif_fail("EGifOpen", code);
  EGifSetGifVersion(gif_, true);  // GIF89a: delays and the loop extension
  std::vector<GifColorType> colours(colours_, GifColorType{0, 0, 0});
  for (size_t i = 0; i < palette.size(); ++i) colours[i] = {palette[i].r, palette[i].g, palette[i].b};
  ColorMapObject* map = GifMakeMapObject(colours_, colours.data());
  if (!map) fail(Status::out_of_memory, "GIF: cannot allocate the colour map");
  const int put = EGifPutScreenDesc(gif_, width, height, 8, 0, map);
  GifFreeMapObject(map);
  if (put == GIF_ERROR) gif_fail("EGifPutScreenDesc", gif_->Error);
  // Loop forever: application extension NETSCAPE2.0, sub-block {1, loop count 0 (little endian)}.
  const uint8_t loop[3] = {1, 0, 0};
  if (EGifPutExtensionLeader(gif_, APPLICATION_EXT_FUNC_CODE) == GIF_ERROR ||
      EGifPutExtensionBlock(gif_, 11, "NETSCAPE2.0") == GIF_ERROR ||
      EGifPutExtensionBlock(gif_, 3, loop) == GIF_ERROR || EGifPutExtensionTrailer(gif_) == GIF_ERROR)
    gif_fail("the loop extension", gif_->Error);
}

GifWriter::~GifWriter() {
  if (gif_) {
    int ignored = 0;
    EGifCloseFile(gif_, &ignored);
  }
}

void GifWriter::add_frame(const uint8_t* indices) {
  require(gif_ != nullptr, "GIF: add_frame after finish");
  const size_t pixels = static_cast<size_t>(width_) * height_;
  const uint8_t largest = *std::max_element(indices, indices + pixels);
  require(largest < palette_size_, "GIF: frame " + std::to_string(frames_) + " uses colour " + std::to_string(largest) +
                                       " of a palette of " + std::to_string(palette_size_));
  // The rectangle that differs from the previous frame (all of the first frame).
  int x0 = 0, y0 = 0, x1 = width_, y1 = height_;
  if (!previous_.empty()) {
    x0 = width_, y0 = height_, x1 = 0, y1 = 0;
    for (int y = 0; y < height_; ++y) {
      const size_t row = static_cast<size_t>(y) * width_;
      for (int x = 0; x < width_; ++x)
        if (indices[row + x] != previous_[row + x]) {
          x0 = std::min(x0, x), x1 = std::max(x1, x + 1), y0 = std::min(y0, y), y1 = std::max(y1, y + 1);
        }
    }
    if (x1 == 0) x0 = y0 = 0, x1 = y1 = 1;  // unchanged: one pixel, so the frame and its delay stay
  }
  const bool masked = !previous_.empty() && transparent_ >= 0;
  const int w = x1 - x0, h = y1 - y0;
  patch_.resize(static_cast<size_t>(w) * h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const size_t at = static_cast<size_t>(y0 + y) * width_ + x0 + x;
      patch_[static_cast<size_t>(y) * w + x] =
          masked && indices[at] == previous_[at] ? static_cast<uint8_t>(transparent_) : indices[at];
    }

  GraphicsControlBlock gcb{};
  gcb.DisposalMode = DISPOSE_DO_NOT;  // the next frame is drawn over this one
  gcb.DelayTime = delay_cs_;
  gcb.TransparentColor = masked ? transparent_ : NO_TRANSPARENT_COLOR;
  GifByteType extension[4];
  const size_t length = EGifGCBToExtension(&gcb, extension);
  if (EGifPutExtension(gif_, GRAPHICS_EXT_FUNC_CODE, static_cast<int>(length), extension) == GIF_ERROR)
    gif_fail("EGifPutExtension", gif_->Error);
  if (EGifPutImageDesc(gif_, x0, y0, w, h, false, nullptr) == GIF_ERROR) gif_fail("EGifPutImageDesc", gif_->Error);
  for (int y = 0; y < h; ++y)
    if (EGifPutLine(gif_, patch_.data() + static_cast<size_t>(y) * w, w) == GIF_ERROR)
      gif_fail("EGifPutLine", gif_->Error);
  previous_.assign(indices, indices + pixels);
  ++frames_;
}

std::string GifWriter::finish() {
  require(gif_ != nullptr, "GIF: finish called twice");
  int code = 0;
  GifFileType* gif = gif_;
  gif_ = nullptr;
  if (EGifCloseFile(gif, &code) == GIF_ERROR) gif_fail("EGifCloseFile", code);
  return std::move(bytes_);
}

}  // namespace coamd::io
