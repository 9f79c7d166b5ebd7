// Test helper: decodes a GIF held in memory with giflib (DGifSlurp) and composites its frames as
// a viewer shows them (sub-rectangles drawn over the previous frame, transparent pixels keeping
// it). Header-only, so only the tests that link giflib include it.
#pragma once

#include <gif_lib.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

namespace coamd::test {

struct DecodedGif {
  int width = 0, height = 0;
  std::vector<std::vector<uint8_t>> frames;  // palette indices, width * height each
  std::vector<int> delays_cs;
  std::vector<GifColorType> palette;
  std::string error;  // empty when the file decoded
};

inline DecodedGif decode_gif(const std::string& bytes) {
  struct Reader {
    const std::string* bytes;
    size_t pos;
  } reader{&bytes, 0};
  auto read = [](GifFileType* gif, GifByteType* out, int n) {
    auto* r = static_cast<Reader*>(gif->UserData);
    const size_t take = std::min<size_t>(n, r->bytes->size() - r->pos);
    std::memcpy(out, r->bytes->data() + r->pos, take);
    r->pos += take;
    return static_cast<int>(take);
  };
  DecodedGif out;
  int code = 0;
  GifFileType* gif = DGifOpen(&reader, read, &code);
  if (!gif) return out.error = GifErrorString(code), out;
  if (DGifSlurp(gif) != GIF_OK || !gif->SColorMap) {
    out.error = gif->SColorMap ? GifErrorString(gif->Error) : "no global colour map";
    DGifCloseFile(gif, &code);
    return out;
  }
  out.width = gif->SWidth;
  out.height = gif->SHeight;
  out.palette.assign(gif->SColorMap->Colors, gif->SColorMap->Colors + gif->SColorMap->ColorCount);
  std::vector<uint8_t> canvas(static_cast<size_t>(out.width) * out.height, 0);
  for (int i = 0; i < gif->ImageCount; ++i) {
    const SavedImage& image = gif->SavedImages[i];
    GraphicsControlBlock gcb{};
    gcb.TransparentColor = NO_TRANSPARENT_COLOR;
    DGifSavedExtensionToGCB(gif, i, &gcb);
    const GifImageDesc& d = image.ImageDesc;
    if (d.Left < 0 || d.Top < 0 || d.Left + d.Width > out.width || d.Top + d.Height > out.height) {
      out.error = "frame " + std::to_string(i) + " lies outside the screen";
      break;
    }
    for (int y = 0; y < d.Height; ++y)
      for (int x = 0; x < d.Width; ++x) {
        const uint8_t v = image.RasterBits[static_cast<size_t>(y) * d.Width + x];
        if (v != gcb.TransparentColor) canvas[static_cast<size_t>(d.Top + y) * out.width + d.Left + x] = v;
      }
    out.frames.push_back(canvas);
    out.delays_cs.push_back(gcb.DelayTime);
  }
  DGifCloseFile(gif, &code);
  return out;
}

}  // namespace coamd::test
