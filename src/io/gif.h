// Animated GIF encoding with giflib: frames of palette indices over one global palette of up to
// 256 colours, a fixed frame delay, looping forever (the NETSCAPE2.0 extension). After the first
// frame only the rectangle that changed is stored, its unchanged pixels transparent (when the
// palette leaves a slot for that), over the previous frame kept in place: a viewer shows the same
// frames, in a smaller file.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

struct GifFileType;

namespace coamd::io {

struct Rgb {
  uint8_t r = 0, g = 0, b = 0;
};

class GifWriter {
 public:
  // delay_cs: the time each frame shows, in hundredths of a second. Status::invalid_argument for
  // an empty or too large image or palette.
  GifWriter(int width, int height, const std::vector<Rgb>& palette, int delay_cs);
  ~GifWriter();
  GifWriter(const GifWriter&) = delete;
  GifWriter& operator=(const GifWriter&) = delete;

  // One frame: width * height indices into the palette, row by row (Status::invalid_argument for
  // an index past the palette).
  void add_frame(const uint8_t* indices);
  // Ends the file and returns its bytes; the writer takes no more frames.
  std::string finish();

 private:
  static int append(GifFileType* gif, const uint8_t* data, int length);
  [[noreturn]] void gif_fail(const char* call, int code) const;
  GifFileType* gif_ = nullptr;
  std::string bytes_;
  int width_, height_, delay_cs_, colours_, palette_size_, frames_ = 0;
  int transparent_ = -1;          // palette index of unchanged pixels, -1 when the palette is full
  std::vector<uint8_t> previous_;  // the last frame's indices
  std::vector<uint8_t> patch_;     // the changed rectangle being written
};

}  // namespace coamd::io
