#include "render/stick_figure.h"

#include <cairo.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <numeric>
#include <vector>

#include "io/gif.h"
#include "runtime/error.h"

namespace coamd::render {
namespace {

using Eigen::Vector3d;

// --- colours and the GIF palette -----------------------------------------------------------------
// Everything is drawn in these colours over one of the bases; anti-aliasing only blends an ink
// with what lies under it, so ramps from each base to each ink hold nearly every pixel value.
constexpr io::Rgb kSky{236, 241, 247}, kFloor{214, 217, 208}, kHeadFill{250, 250, 250};
constexpr io::Rgb kGrid{150, 155, 146}, kPath{96, 160, 96}, kShadow{178, 180, 172}, kLeft{35, 105, 215},
    kRight{230, 95, 30}, kMiddle{55, 55, 60}, kText{25, 25, 30};
constexpr int kRampLevels = 11;

void set_colour(cairo_t* cr, const io::Rgb& c, double alpha = 1.0) {
  cairo_set_source_rgba(cr, c.r / 255.0, c.g / 255.0, c.b / 255.0, alpha);
}

struct Palette {
  std::vector<io::Rgb> colours;
  std::vector<uint8_t> nearest;  // [32 * 32 * 32]: the palette index nearest to a 5-bit RGB cell

  Palette() {
    const io::Rgb bases[] = {kSky, kFloor, kHeadFill};
    const io::Rgb inks[] = {kGrid, kPath, kShadow, kLeft, kRight, kMiddle, kText};
    for (const auto& base : bases) {
      colours.push_back(base);
      for (const auto& ink : inks)
        for (int level = 1; level <= kRampLevels; ++level) {
          const double w = static_cast<double>(level) / kRampLevels;
          auto mix = [&](uint8_t a, uint8_t b) { return static_cast<uint8_t>(std::lround(a + w * (b - a))); };
          colours.push_back({mix(base.r, ink.r), mix(base.g, ink.g), mix(base.b, ink.b)});
        }
    }
    nearest.resize(32 * 32 * 32);
    for (int cell = 0; cell < 32 * 32 * 32; ++cell) {
      const int r = (cell >> 10) * 8 + 4, g = (cell >> 5 & 31) * 8 + 4, b = (cell & 31) * 8 + 4;
      int best = 0, best_d = 1 << 30;
      for (size_t i = 0; i < colours.size(); ++i) {
        const int dr = r - colours[i].r, dg = g - colours[i].g, db = b - colours[i].b;
        const int d = 3 * dr * dr + 4 * dg * dg + 2 * db * db;  // rough perceptual weights
        if (d < best_d) best_d = d, best = static_cast<int>(i);
      }
      nearest[cell] = static_cast<uint8_t>(best);
    }
  }

  // An opaque Cairo RGB24 surface to palette indices.
  void quantise(cairo_surface_t* surface, std::vector<uint8_t>& indices) const {
    cairo_surface_flush(surface);
    const int w = cairo_image_surface_get_width(surface), h = cairo_image_surface_get_height(surface);
    const int stride = cairo_image_surface_get_stride(surface);
    const unsigned char* data = cairo_image_surface_get_data(surface);
    indices.resize(static_cast<size_t>(w) * h);
    for (int y = 0; y < h; ++y) {
      const auto* row = reinterpret_cast<const uint32_t*>(data + static_cast<size_t>(y) * stride);
      uint8_t* out = indices.data() + static_cast<size_t>(y) * w;
      for (int x = 0; x < w; ++x) {
        const uint32_t v = row[x];
        out[x] = nearest[(v >> 9 & 0x7c00) | (v >> 6 & 0x3e0) | (v >> 3 & 0x1f)];
      }
    }
  }
};

// --- the scene: camera path, bones, sizes ---------------------------------------------------------

constexpr double kFieldOfView = 40.0 * M_PI / 180.0;  // vertical
constexpr double kElevation = 16.0 * M_PI / 180.0;    // camera above the horizontal
constexpr double kAzimuth = 35.0 * M_PI / 180.0;      // from the subject's front towards its left
constexpr double kGridStep = 0.5, kGridReach = 8.0;   // metres
constexpr double kLimbWidth = 0.045, kHeadRadius = 0.1;

enum Side { left, right, middle };

struct Camera {
  Vector3d eye, forward, right, up;
  double focal, cx, cy;
  // Screen position and depth (metres along the view axis).
  Vector3d project(const Vector3d& p) const {
    const Vector3d v = p - eye;
    const double z = v.dot(forward);
    return {cx + focal * v.dot(right) / z, cy - focal * v.dot(up) / z, z};
  }
};

struct Scene {
  const data::Motion* motion;
  const data::Skeleton* skeleton;
  std::vector<Side> side;             // [joint]: the colour of the bone ending there
  std::vector<Vector3d> target;       // [frame]: where the camera looks
  Vector3d away;                      // unit vector from the target to the camera
  double distance;                    // from the target to the camera
  double fps;

  Vector3d joint(int t, int j) const {
    const float* p = motion->at(t, j);
    return {p[0], p[1], p[2]};
  }
  Camera camera(int t, double width, double height) const {
    Camera c;
    c.eye = target[t] + distance * away;
    c.forward = -away;
    c.right = c.forward.cross(Vector3d::UnitY()).normalized();
    c.up = c.right.cross(c.forward);
    c.focal = 0.5 * height / std::tan(0.5 * kFieldOfView);
    c.cx = 0.5 * width;
    c.cy = 0.54 * height;  // a little low: the caption takes the top
    return c;
  }
};

Scene make_scene(const data::Motion& motion, const data::Skeleton& skeleton, const RenderOptions& options) {
  Scene s{&motion, &skeleton, {}, {}, {}, 0.0, options.fps};
  const int J = skeleton.num_joints(), T = motion.frames;
  // A joint that mirrors to another is on the side its name starts with ("l_knee", KIT's "LK").
  for (int j = 0; j < J; ++j)
    s.side.push_back(skeleton.mirror[j] == j ? middle : (skeleton.joint_names[j][0] | 0x20) == 'l' ? left : right);

  // Facing at frame 0 (forward = up x across); +Z when the hips and shoulders give none.
  const Vector3d across = s.joint(0, skeleton.r_hip) - s.joint(0, skeleton.l_hip) + s.joint(0, skeleton.r_shoulder) -
                          s.joint(0, skeleton.l_shoulder);
  Vector3d facing(across.z(), 0.0, -across.x());
  facing = facing.norm() > 1e-9 ? facing.normalized() : Vector3d::UnitZ();
  const Vector3d subject_left(facing.z(), 0.0, -facing.x());
  const Vector3d horizontal = std::cos(kAzimuth) * facing + std::sin(kAzimuth) * subject_left;
  s.away = std::cos(kElevation) * horizontal + std::sin(kElevation) * Vector3d::UnitY();

  // Body height: the tallest extent over the clip (at least 0.5 m, for crouched or lying clips).
  double lowest = INFINITY, highest = -INFINITY;
  for (size_t i = 1; i < motion.xyz.size(); i += 3)
    lowest = std::min<double>(lowest, motion.xyz[i]), highest = std::max<double>(highest, motion.xyz[i]);
  const double height = std::max(0.5, highest - std::min(lowest, 0.0));
  const double tan_half = std::tan(0.5 * kFieldOfView);
  s.distance = 1.85 * height / (2.0 * tan_half);  // the body fills about half the frame height

  s.target.resize(T);
  if (options.camera == CameraMode::follow) {
    // The root's floor position averaged over +-1 s: smooth, yet close. The window shrinks
    // symmetrically at the ends, so a steady walk stays centred up to the last frame.
    const int reach = std::max(1, static_cast<int>(std::lround(options.fps)));
    for (int t = 0; t < T; ++t) {
      Vector3d sum = Vector3d::Zero();
      const int half = std::min({reach, t, T - 1 - t}), a = t - half, b = t + half;
      for (int u = a; u <= b; ++u) sum += s.joint(u, 0);
      s.target[t] = sum / (b - a + 1);
    }
  } else {
    Vector3d lo = s.joint(0, 0), hi = lo;
    for (int t = 1; t < T; ++t) lo = lo.cwiseMin(s.joint(t, 0)), hi = hi.cwiseMax(s.joint(t, 0));
    const double radius = 0.5 * std::hypot(hi.x() - lo.x(), hi.z() - lo.z()) + 0.5;
    const double tan_half_width = tan_half * options.width / options.height;
    s.distance = std::max(s.distance, radius / std::min(tan_half, tan_half_width) + radius);
    std::fill(s.target.begin(), s.target.end(), 0.5 * (lo + hi));
  }
  for (auto& target : s.target) target.y() = 0.5 * height;
  return s;
}

// --- drawing --------------------------------------------------------------------------------------

void line(cairo_t* cr, const Camera& cam, const Vector3d& a, const Vector3d& b) {
  const Vector3d pa = cam.project(a), pb = cam.project(b);
  cairo_move_to(cr, pa.x(), pa.y());
  cairo_line_to(cr, pb.x(), pb.y());
}

// The floor: background colours split at the horizon, grid lines around the target (each clipped
// to the space in front of the camera), a haze of floor colour that fades them towards the
// horizon (one gradient instead of per-segment alphas: a few strokes per frame), the root's path.
constexpr double kNear = 0.3;  // metres in front of the camera where floor lines are cut

void draw_floor(cairo_t* cr, const Scene& s, const Camera& cam, int t, double width, double height) {
  const double horizon = cam.cy - cam.focal * std::tan(kElevation);
  set_colour(cr, kSky);
  cairo_rectangle(cr, 0, 0, width, height);
  cairo_fill(cr);
  set_colour(cr, kFloor);
  cairo_rectangle(cr, 0, horizon, width, height - horizon);
  cairo_fill(cr);

  const Vector3d centre(s.target[t].x(), 0.0, s.target[t].z());
  const int lines = static_cast<int>(2 * kGridReach / kGridStep) + 1;
  const double x0 = std::floor((centre.x() - kGridReach) / kGridStep) * kGridStep;
  const double z0 = std::floor((centre.z() - kGridReach) / kGridStep) * kGridStep;
  for (int axis = 0; axis < 2; ++axis)
    for (int i = 0; i < lines; ++i) {
      Vector3d a = axis ? Vector3d(x0, 0, z0 + i * kGridStep) : Vector3d(x0 + i * kGridStep, 0, z0);
      Vector3d b = a + 2 * kGridReach * (axis ? Vector3d::UnitX() : Vector3d::UnitZ());
      const double za = (a - cam.eye).dot(cam.forward), zb = (b - cam.eye).dot(cam.forward);
      if (za < kNear && zb < kNear) continue;
      if (za < kNear) a += (b - a) * (kNear - za) / (zb - za);
      if (zb < kNear) b += (a - b) * (kNear - zb) / (za - zb);
      line(cr, cam, a, b);
    }
  cairo_set_line_width(cr, 1.0);
  set_colour(cr, kGrid);
  cairo_stroke(cr);
  cairo_pattern_t* haze = cairo_pattern_create_linear(0, horizon, 0, horizon + 0.45 * (height - horizon));
  cairo_pattern_add_color_stop_rgba(haze, 0, kFloor.r / 255.0, kFloor.g / 255.0, kFloor.b / 255.0, 1.0);
  cairo_pattern_add_color_stop_rgba(haze, 1, kFloor.r / 255.0, kFloor.g / 255.0, kFloor.b / 255.0, 0.0);
  cairo_set_source(cr, haze);
  cairo_rectangle(cr, 0, horizon, width, height - horizon);
  cairo_fill(cr);
  cairo_pattern_destroy(haze);

  cairo_set_line_width(cr, 2.0);
  cairo_set_line_join(cr, CAIRO_LINE_JOIN_ROUND);
  for (int u = 0; u < s.motion->frames; ++u) {
    Vector3d root = s.joint(u, 0);
    root.y() = 0;
    const Vector3d p = cam.project(root);
    if (p.z() < kNear) continue;
    if (u == 0) cairo_move_to(cr, p.x(), p.y());
    else cairo_line_to(cr, p.x(), p.y());
  }
  set_colour(cr, kPath, 0.8);
  cairo_stroke(cr);
}

void draw_figure(cairo_t* cr, const Scene& s, const Camera& cam, int t) {
  const data::Skeleton& sk = *s.skeleton;
  const int J = sk.num_joints();
  cairo_set_line_cap(cr, CAIRO_LINE_CAP_ROUND);
  // Shadow: the bones dropped onto the floor.
  for (int j = 1; j < J; ++j) {
    Vector3d a = s.joint(t, sk.parents[j]), b = s.joint(t, j);
    a.y() = b.y() = 0;
    line(cr, cam, a, b);
  }
  cairo_set_line_width(cr, std::max(1.5, cam.focal * kLimbWidth / s.distance));
  set_colour(cr, kShadow);
  cairo_stroke(cr);

  // Bones, far ones first, as thick as a limb at their depth.
  std::vector<int> order(J - 1);
  std::iota(order.begin(), order.end(), 1);
  std::vector<double> depth(J);
  for (int j = 0; j < J; ++j) depth[j] = cam.project(s.joint(t, j)).z();
  std::sort(order.begin(), order.end(), [&](int a, int b) {
    return depth[a] + depth[sk.parents[a]] > depth[b] + depth[sk.parents[b]];
  });
  const io::Rgb side_colour[] = {kLeft, kRight, kMiddle};
  for (const int j : order) {
    line(cr, cam, s.joint(t, sk.parents[j]), s.joint(t, j));
    const double z = 0.5 * (depth[j] + depth[sk.parents[j]]);
    cairo_set_line_width(cr, std::max(1.5, cam.focal * kLimbWidth / std::max(z, 0.1)));
    set_colour(cr, side_colour[s.side[j]]);
    cairo_stroke(cr);
  }

  // Head: a disc past the head joint along the neck, with a dot for the nose (the facing).
  const int head = sk.joint("head"), neck = sk.joint("neck");
  if (head < 0 || neck < 0) return;
  const Vector3d up = (s.joint(t, head) - s.joint(t, neck)).normalized();
  const Vector3d centre = s.joint(t, head) + 0.6 * kHeadRadius * up;
  const Vector3d c = cam.project(centre);
  if (c.z() < 0.1) return;
  cairo_arc(cr, c.x(), c.y(), cam.focal * kHeadRadius / c.z(), 0, 2 * M_PI);
  set_colour(cr, kHeadFill);
  cairo_fill_preserve(cr);
  cairo_set_line_width(cr, std::max(1.5, 0.5 * cam.focal * kLimbWidth / c.z()));
  set_colour(cr, kMiddle);
  cairo_stroke(cr);
  const Vector3d across = s.joint(t, sk.r_hip) - s.joint(t, sk.l_hip) + s.joint(t, sk.r_shoulder) -
                          s.joint(t, sk.l_shoulder);
  const Vector3d forward = up.cross(across);
  if (forward.norm() < 1e-9) return;
  const Vector3d nose = cam.project(centre + kHeadRadius * forward.normalized());
  cairo_arc(cr, nose.x(), nose.y(), std::max(1.5, 0.25 * cam.focal * kHeadRadius / nose.z()), 0, 2 * M_PI);
  cairo_fill(cr);
}

void select_font(cairo_t* cr, double size) {
  cairo_select_font_face(cr, "DejaVu Sans", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
  cairo_set_font_size(cr, size);
}

// The caption, word-wrapped to `width` minus margins, at most three lines (the last cut with an
// ellipsis), from the top.
void draw_caption(cairo_t* cr, const std::string& caption, double x0, double width, double font) {
  if (caption.empty()) return;
  select_font(cr, font);
  const double margin = 0.6 * font, room = width - 2 * margin;
  auto fits = [&](const std::string& text) {
    cairo_text_extents_t e;
    cairo_text_extents(cr, text.c_str(), &e);
    return e.x_advance <= room;
  };
  std::vector<std::string> lines(1);
  size_t pos = 0;
  while (pos < caption.size()) {
    const size_t space = caption.find(' ', pos);
    const std::string word = caption.substr(pos, space == std::string::npos ? std::string::npos : space - pos);
    pos = space == std::string::npos ? caption.size() : space + 1;
    if (word.empty()) continue;
    const std::string joined = lines.back().empty() ? word : lines.back() + " " + word;
    if (fits(joined) || lines.back().empty()) lines.back() = joined;
    else lines.push_back(word);
  }
  constexpr size_t kMaxLines = 3;
  if (lines.size() > kMaxLines) {
    lines.resize(kMaxLines);
    lines.back() += " \u2026";
  }
  for (auto& l : lines)  // a single word wider than the room, or the ellipsis: cut characters
    while (!fits(l) && l.size() > 4) l.erase(l.size() - 5, 1);
  set_colour(cr, kText);
  for (size_t i = 0; i < lines.size(); ++i) {
    cairo_move_to(cr, x0 + margin, margin + font * (1.0 + 1.25 * i));
    cairo_show_text(cr, lines[i].c_str());
  }
}

void draw_label(cairo_t* cr, const std::string& text, double x0, double height, double font) {
  select_font(cr, font);
  set_colour(cr, kText);
  cairo_move_to(cr, x0 + 0.6 * font, height - 0.6 * font);
  cairo_show_text(cr, text.c_str());
}

std::string frame_label(const Scene& s, int t, bool with_total) {
  char text[96];
  if (with_total)
    std::snprintf(text, sizeof text, "frame %d/%d  %.2f s", t + 1, s.motion->frames, t / s.fps);
  else
    std::snprintf(text, sizeof text, "frame %d  %.2f s", t + 1, t / s.fps);
  return text;
}

// One view of frame t in the rectangle [x0, x0 + width) x [0, height).
void draw_panel(cairo_t* cr, const Scene& s, int t, double x0, double width, double height) {
  cairo_save(cr);
  cairo_rectangle(cr, x0, 0, width, height);
  cairo_clip(cr);
  cairo_translate(cr, x0, 0);
  const Camera cam = s.camera(t, width, height);
  draw_floor(cr, s, cam, t, width, height);
  draw_figure(cr, s, cam, t);
  cairo_restore(cr);
}

double font_size(const RenderOptions& o) { return std::max(10.0, std::min(o.width, o.height) / 22.0); }

struct SurfaceDeleter {
  void operator()(cairo_surface_t* s) const { cairo_surface_destroy(s); }
};
struct ContextDeleter {
  void operator()(cairo_t* c) const { cairo_destroy(c); }
};
using Surface = std::unique_ptr<cairo_surface_t, SurfaceDeleter>;
using Context = std::unique_ptr<cairo_t, ContextDeleter>;

std::pair<Surface, Context> canvas(int width, int height) {
  Surface surface(cairo_image_surface_create(CAIRO_FORMAT_RGB24, width, height));
  if (cairo_surface_status(surface.get()) != CAIRO_STATUS_SUCCESS)
    fail(Status::out_of_memory, "render: cannot create a " + std::to_string(width) + "x" + std::to_string(height) +
                                    " image: " + cairo_status_to_string(cairo_surface_status(surface.get())));
  Context cr(cairo_create(surface.get()));
  return {std::move(surface), std::move(cr)};
}

void check_inputs(const data::Motion& motion, const data::Skeleton& skeleton, const RenderOptions& o,
                  const char* what) {
  data::check_motion(motion, skeleton, what);
  require(o.width >= 64 && o.height >= 64 && o.width <= 4096 && o.height <= 4096,
          std::string(what) + ": the image size must be 64..4096 pixels, not " + std::to_string(o.width) + "x" +
              std::to_string(o.height));
  require(o.fps > 0.0 && std::isfinite(o.fps), std::string(what) + ": fps must be positive");
}

}  // namespace

CameraMode camera_mode_by_name(const std::string& name) {
  if (name == "follow") return CameraMode::follow;
  if (name == "whole") return CameraMode::whole;
  fail(Status::invalid_argument, "unknown camera '" + name + "' (expected follow or whole)");
}

std::string render_gif(const data::Motion& motion, const data::Skeleton& skeleton, const RenderOptions& options) {
  check_inputs(motion, skeleton, options, "render_gif");
  const Scene scene = make_scene(motion, skeleton, options);
  static const Palette palette;
  const int delay = std::max(1, static_cast<int>(std::lround(100.0 / options.fps)));
  io::GifWriter gif(options.width, options.height, palette.colours, delay);
  auto [surface, cr] = canvas(options.width, options.height);
  const double font = font_size(options);
  std::vector<uint8_t> indices;
  for (int t = 0; t < motion.frames; ++t) {
    draw_panel(cr.get(), scene, t, 0, options.width, options.height);
    draw_caption(cr.get(), options.caption, 0, options.width, font);
    draw_label(cr.get(), frame_label(scene, t, true), 0, options.height, 0.85 * font);
    palette.quantise(surface.get(), indices);
    gif.add_frame(indices.data());
  }
  return gif.finish();
}

std::string render_png_strip(const data::Motion& motion, const data::Skeleton& skeleton,
                             const RenderOptions& options, int key_frames) {
  check_inputs(motion, skeleton, options, "render_png_strip");
  require(key_frames >= 1 && key_frames <= motion.frames,
          "render_png_strip: key frames must be 1.." + std::to_string(motion.frames) + " (the motion's frames), not " +
              std::to_string(key_frames));
  require(static_cast<int64_t>(key_frames) * options.width <= 32767,
          "render_png_strip: the strip would be wider than 32767 pixels");
  const Scene scene = make_scene(motion, skeleton, options);
  const int width = key_frames * options.width;
  auto [surface, cr] = canvas(width, options.height);
  const double font = font_size(options);
  for (int k = 0; k < key_frames; ++k) {
    const int t = key_frames == 1 ? 0 : static_cast<int>(std::lround(k * (motion.frames - 1.0) / (key_frames - 1)));
    draw_panel(cr.get(), scene, t, k * options.width, options.width, options.height);
    draw_label(cr.get(), frame_label(scene, t, false), k * options.width, options.height, 0.85 * font);
  }
  set_colour(cr.get(), kGrid);
  cairo_set_line_width(cr.get(), 1.0);
  for (int k = 1; k < key_frames; ++k) {
    cairo_move_to(cr.get(), k * options.width + 0.5, 0);
    cairo_line_to(cr.get(), k * options.width + 0.5, options.height);
  }
  cairo_stroke(cr.get());
  draw_caption(cr.get(), options.caption, 0, width, font);
  cairo_surface_flush(surface.get());
  std::string bytes;
  const auto status = cairo_surface_write_to_png_stream(
      surface.get(),
      [](void* closure, const unsigned char* data, unsigned int length) {
        static_cast<std::string*>(closure)->append(reinterpret_cast<const char*>(data), length);
        return CAIRO_STATUS_SUCCESS;
      },
      &bytes);
  if (status != CAIRO_STATUS_SUCCESS)
    fail(Status::internal, std::string("render_png_strip: PNG encoding failed: ") + cairo_status_to_string(status));
  return bytes;
}

}  // namespace coamd::render
