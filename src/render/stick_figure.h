// Pictures of a motion a person can look at: an animated GIF or a PNG strip of key frames of a
// stick figure (the skeleton's bones, the subject's left blue, right orange, the spine and head
// dark), its shadow and root path on a floor grid in perspective, seen from a fixed 3/4 view
// (from the front-left of the subject's facing at frame 0) by a camera that follows the root
// smoothly or frames the whole motion; the caption on top and the frame counter below. Drawn with
// Cairo; the GIF is quantised to a fixed palette (the drawing's few colours and their blends over
// the backgrounds) and encoded with giflib (io/gif.h).
#pragma once

#include <string>

#include "data/motion.h"
#include "data/skeleton.h"

namespace coamd::render {

enum class CameraMode {
  follow,  // aims at the root's path averaged over +-1 s
  whole,   // one fixed camera that sees the whole motion
};

struct RenderOptions {
  int width = 480, height = 360;  // of a GIF frame, and of each panel of a strip
  std::string caption;            // drawn at the top, wrapped; none when empty
  double fps = 20.0;              // the motion's frame rate (GIF delay, times on the counter)
  CameraMode camera = CameraMode::follow;
};

// "follow" or "whole"; Status::invalid_argument otherwise.
CameraMode camera_mode_by_name(const std::string& name);

// The bytes of an animated GIF with one frame per motion frame, looping. Status::invalid_argument
// or numeric_error for a motion that is not the skeleton's or has a non-finite value, and for
// sizes out of range.
std::string render_gif(const data::Motion& motion, const data::Skeleton& skeleton, const RenderOptions& options);

// The bytes of a PNG of `key_frames` frames evenly spaced over the motion (the first and the last
// included), side by side: key_frames * width by height pixels, the caption across the top, each
// panel labelled with its frame and time. key_frames must be 1..frames.
std::string render_png_strip(const data::Motion& motion, const data::Skeleton& skeleton,
                             const RenderOptions& options, int key_frames);

}  // namespace coamd::render
