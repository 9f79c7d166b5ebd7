#include "data/bvh.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <sstream>

#include "data/canonicalize.h"
#include "data/files.h"
#include "io/atomic_file.h"
#include "runtime/error.h"

namespace coamd::data {
namespace {

// Whitespace-separated tokens with the line each came from.
class Tokens {
 public:
  Tokens(const std::string& text, const std::string& file) : file_(file) {
    const auto lines = split_lines(text);
    for (size_t i = 0; i < lines.size(); ++i) {
      std::istringstream in(lines[i]);
      std::string token;
      while (in >> token) tokens_.push_back({token, static_cast<int>(i + 1)});
    }
  }
  bool done() const { return pos_ >= tokens_.size(); }
  size_t remaining() const { return tokens_.size() - pos_; }
  int line() const { return done() ? (tokens_.empty() ? 1 : tokens_.back().line) : tokens_[pos_].line; }
  const std::string& peek() const {
    static const std::string end = "<end of file>";
    return done() ? end : tokens_[pos_].text;
  }
  std::string next() {
    if (done()) error("unexpected end of file");
    return tokens_[pos_++].text;
  }
  void expect(const std::string& word) {
    const int at = line();
    const std::string got = next();
    if (got != word) error_at(at, "expected '" + word + "', found '" + got + "'");
  }
  double number() {
    const int at = line();
    const std::string text = next();
    char* end = nullptr;
    const double value = std::strtod(text.c_str(), &end);
    if (end != text.c_str() + text.size() || !std::isfinite(value))
      error_at(at, "expected a number, found '" + text + "'");
    return value;
  }
  // The rest of the current token's line, from the next token on (joint names may have spaces).
  std::string rest_of_line() {
    const int at = line();
    std::string text = next();
    while (!done() && tokens_[pos_].line == at) text += " " + tokens_[pos_++].text;
    return text;
  }
  [[noreturn]] void error(const std::string& what) const { error_at(line(), what); }
  [[noreturn]] void error_at(int at, const std::string& what) const {
    fail(Status::format_error, file_ + ":" + std::to_string(at) + ": " + what);
  }

 private:
  struct Token {
    std::string text;
    int line;
  };
  std::vector<Token> tokens_;
  size_t pos_ = 0;
  std::string file_;
};

BvhChannel parse_channel(Tokens& in) {
  static const char* names[] = {"Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation"};
  const int at = in.line();
  const std::string name = in.next();
  for (int i = 0; i < 6; ++i)
    if (name == names[i]) return static_cast<BvhChannel>(i);
  in.error_at(at, "unknown channel '" + name + "'");
}

// Positions (joints x frames) any file may hold, beyond 4 per byte of it.
constexpr double kMaxPositions = 1e6;

// Joints nest this deep at most: real rigs are 10-20 deep, and the recursion must not exhaust
// the stack on a hostile file.
constexpr int kMaxJointDepth = 256;

void parse_joint(Tokens& in, Bvh& bvh, int parent, const std::string& name, int depth = 1) {
  if (depth > kMaxJointDepth) in.error("joints nest deeper than " + std::to_string(kMaxJointDepth) + " levels");
  const int index = static_cast<int>(bvh.joints.size());
  bvh.joints.push_back({name, parent, {}, {}, bvh.channels});
  in.expect("{");
  in.expect("OFFSET");
  for (int c = 0; c < 3; ++c) bvh.joints[index].offset[c] = in.number();
  if (in.peek() == "CHANNELS") {
    in.next();
    const int at = in.line();
    const double count = in.number();
    if (count < 0 || count > 6 || count != std::floor(count)) in.error_at(at, "CHANNELS count must be 0..6");
    for (int c = 0; c < static_cast<int>(count); ++c) bvh.joints[index].channels.push_back(parse_channel(in));
    bvh.channels += static_cast<int>(count);
  }
  for (;;) {
    const std::string word = in.peek();
    if (word == "}") {
      in.next();
      return;
    }
    if (word == "JOINT") {
      in.next();
      parse_joint(in, bvh, index, in.rest_of_line(), depth + 1);
    } else if (word == "End") {
      in.next();
      in.expect("Site");
      bvh.joints.push_back({name + "/End Site", index, {}, {}, bvh.channels});
      const int site = static_cast<int>(bvh.joints.size()) - 1;
      in.expect("{");
      in.expect("OFFSET");
      for (int c = 0; c < 3; ++c) bvh.joints[site].offset[c] = in.number();
      in.expect("}");
    } else {
      in.error("expected JOINT, End Site or '}', found '" + word + "'");
    }
  }
}

// Column-vector rotation about one axis, degrees.
using Mat3 = std::array<double, 9>;
Mat3 axis_rotation(int axis, double degrees) {
  const double a = degrees * M_PI / 180.0, c = std::cos(a), s = std::sin(a);
  switch (axis) {
    case 0: return {1, 0, 0, 0, c, -s, 0, s, c};
    case 1: return {c, 0, s, 0, 1, 0, -s, 0, c};
    default: return {c, -s, 0, s, c, 0, 0, 0, 1};
  }
}
Mat3 multiply(const Mat3& a, const Mat3& b) {
  Mat3 r{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k) r[i * 3 + j] += a[i * 3 + k] * b[k * 3 + j];
  return r;
}

// An import longer than this (14 h at 20 fps), or upsampled more than this, is a corrupt Frame
// Time, not a recording; both bound the output by the file's frames.
constexpr double kMaxImportFrames = 1e6;
constexpr double kMaxUpsampling = 16;

}  // namespace

int Bvh::joint(const std::string& name) const {
  for (size_t j = 0; j < joints.size(); ++j)
    if (joints[j].name == name) return static_cast<int>(j);
  return -1;
}

Bvh parse_bvh(const std::string& text, const std::string& file) {
  Tokens in(text, file);
  Bvh bvh;
  in.expect("HIERARCHY");
  in.expect("ROOT");
  parse_joint(in, bvh, -1, in.rest_of_line());
  in.expect("MOTION");
  in.expect("Frames:");
  int at = in.line();
  const double frames = in.number();
  if (frames < 1 || frames != std::floor(frames) || frames > 1e8) in.error_at(at, "Frames must be a positive integer");
  bvh.frames = static_cast<int>(frames);
  in.expect("Frame");
  in.expect("Time:");
  at = in.line();
  bvh.frame_time = in.number();
  if (!(bvh.frame_time > 0.0)) in.error_at(at, "Frame Time must be positive");
  // Reserve no more than the file has values for: the Frames count is not trusted.
  bvh.values.reserve(std::min(static_cast<size_t>(bvh.frames) * bvh.channels, in.remaining()));
  for (int t = 0; t < bvh.frames; ++t) {
    if (in.done())
      in.error("the file ends after " + std::to_string(t) + " of " + std::to_string(bvh.frames) + " frames");
    const int frame_line = in.line();
    for (int c = 0; c < bvh.channels; ++c) {
      if (in.line() != frame_line || in.done())
        in.error_at(frame_line, "frame " + std::to_string(t) + " has " + std::to_string(c) + " values, expected " +
                                    std::to_string(bvh.channels));
      bvh.values.push_back(in.number());
    }
    if (!in.done() && in.line() == frame_line)
      in.error_at(frame_line, "frame " + std::to_string(t) + " has more than " + std::to_string(bvh.channels) +
                                  " values");
  }
  if (!in.done()) in.error("unexpected text after the last frame");
  // Forward kinematics keeps a position per joint and frame: a file of many channel-less joints
  // must not ask for memory its size does not justify (a real rig is far below this bound).
  const double positions = static_cast<double>(bvh.frames) * static_cast<double>(bvh.joints.size());
  if (positions > kMaxPositions + 4.0 * static_cast<double>(text.size()))
    in.error(std::to_string(bvh.joints.size()) + " joints over " + std::to_string(bvh.frames) +
             " frames are more positions than a file of " + std::to_string(text.size()) + " bytes can describe");
  return bvh;
}

Bvh read_bvh(const std::string& path) { return parse_bvh(io::read_file(path), path); }

std::vector<double> bvh_positions(const Bvh& bvh) {
  const size_t J = bvh.joints.size();
  std::vector<double> out(static_cast<size_t>(bvh.frames) * J * 3);
  std::vector<Mat3> rotation(J);
  for (int t = 0; t < bvh.frames; ++t) {
    const double* values = bvh.values.data() + static_cast<size_t>(t) * bvh.channels;
    double* pos = out.data() + static_cast<size_t>(t) * J * 3;
    for (size_t j = 0; j < J; ++j) {
      const BvhJoint& joint = bvh.joints[j];
      std::array<double, 3> local = joint.offset;
      Mat3 r{1, 0, 0, 0, 1, 0, 0, 0, 1};
      for (size_t c = 0; c < joint.channels.size(); ++c) {
        const int kind = static_cast<int>(joint.channels[c]);
        const double v = values[joint.first_channel + c];
        if (kind < 3) local[kind] = v;
        else r = multiply(r, axis_rotation(kind - 3, v));
      }
      if (joint.parent < 0) {
        rotation[j] = r;
        for (int c = 0; c < 3; ++c) pos[j * 3 + c] = local[c];
        continue;
      }
      const Mat3& pr = rotation[joint.parent];
      rotation[j] = multiply(pr, r);
      for (int c = 0; c < 3; ++c)
        pos[j * 3 + c] = pos[joint.parent * 3 + c] + pr[c * 3] * local[0] + pr[c * 3 + 1] * local[1] +
                         pr[c * 3 + 2] * local[2];
    }
  }
  return out;
}

JointMap parse_joint_map(const std::string& text, const std::string& file, const Skeleton& skeleton) {
  JointMap map;
  map.sources.resize(skeleton.num_joints());
  std::vector<int> defined_at(skeleton.num_joints(), 0);
  const auto lines = split_lines(text);
  for (size_t i = 0; i < lines.size(); ++i) {
    const std::string where = file + ":" + std::to_string(i + 1) + ": ";
    const std::string line = trim(lines[i].substr(0, lines[i].find('#')));
    if (line.empty()) continue;
    const size_t eq = line.find('=');
    if (eq == std::string::npos) fail(Status::format_error, where + "expected '<joint> = <rig joint>'");
    const std::string name = trim(line.substr(0, eq));
    std::string source = trim(line.substr(eq + 1));
    const int j = skeleton.joint(name);
    if (j < 0) fail(Status::format_error, where + "'" + name + "' is not a " + skeleton.name + " joint");
    if (defined_at[j])
      fail(Status::format_error, where + "'" + name + "' is already mapped on line " + std::to_string(defined_at[j]));
    defined_at[j] = static_cast<int>(i + 1);
    std::vector<std::string> names;
    if (source.compare(0, 4, "mid(") == 0) {
      if (source.back() != ')') fail(Status::format_error, where + "mid( lacks its ')'");
      for (const auto& part : split(source.substr(4, source.size() - 5), ',')) names.push_back(trim(part));
      if (names.size() != 2) fail(Status::format_error, where + "mid() takes two rig joints");
    } else {
      names.push_back(source);
    }
    for (const auto& n : names)
      if (n.empty()) fail(Status::format_error, where + "empty rig joint name");
    map.sources[j] = names;
  }
  std::string missing;
  for (int j = 0; j < skeleton.num_joints(); ++j)
    if (!defined_at[j]) missing += (missing.empty() ? "" : ", ") + skeleton.joint_names[j];
  if (!missing.empty()) fail(Status::format_error, file + ": no mapping for " + missing);
  return map;
}

JointMap read_joint_map(const std::string& path, const Skeleton& skeleton) {
  return parse_joint_map(io::read_file(path), path, skeleton);
}

Motion import_bvh(const Bvh& bvh, const JointMap& map, const Skeleton& skeleton, const BvhImportOptions& options) {
  require(map.sources.size() == static_cast<size_t>(skeleton.num_joints()),
          "import_bvh: the joint map is not for the " + skeleton.name + " skeleton");
  require(options.scale > 0.0 && options.fps > 0.0, "import_bvh: scale and fps must be positive");
  const int J = skeleton.num_joints();
  std::vector<std::vector<int>> rig(J);
  for (int j = 0; j < J; ++j)
    for (const auto& name : map.sources[j]) {
      const int r = bvh.joint(name);
      require(r >= 0, "import_bvh: the map's rig joint '" + name + "' (for " + skeleton.joint_names[j] +
                          ") is not in the BVH file");
      rig[j].push_back(r);
    }
  const auto global = bvh_positions(bvh);
  const size_t R = bvh.joints.size();
  const int n = bvh.frames;
  std::vector<double> mapped(static_cast<size_t>(n) * J * 3, 0.0);
  double lowest = INFINITY;
  for (int t = 0; t < n; ++t)
    for (int j = 0; j < J; ++j)
      for (int c = 0; c < 3; ++c) {
        double sum = 0.0;
        for (const int r : rig[j]) sum += global[(static_cast<size_t>(t) * R + r) * 3 + c];
        const double v = sum / static_cast<double>(rig[j].size()) * options.scale;
        mapped[(static_cast<size_t>(t) * J + j) * 3 + c] = v;
        if (c == 1) lowest = std::min(lowest, v);
      }
  if (options.floor)
    for (size_t i = 1; i < mapped.size(); i += 3) mapped[i] -= lowest;
  // The motion is float: a position beyond its range (or an overflow to infinity) has no value.
  for (const double v : mapped)
    if (!(std::abs(v) <= std::numeric_limits<float>::max()))
      fail(Status::format_error, "import_bvh: joint positions overflow a float (an OFFSET or channel value is too large)");

  const double src_fps = 1.0 / bvh.frame_time;
  // A small tolerance keeps k = (n - 1) * fps / src_fps when it is an integer up to rounding.
  const double last_frame = std::floor((n - 1) * options.fps / src_fps + 1e-9);
  if (!(last_frame < kMaxImportFrames) || !(last_frame <= kMaxUpsampling * n)) {
    char what[256];
    std::snprintf(what, sizeof what,
                  "import_bvh: %d frames of %g s resample to %.17g frames at %g fps (at most %g times as many "
                  "and %g)",
                  n, bvh.frame_time, last_frame + 1, options.fps, kMaxUpsampling, kMaxImportFrames);
    fail(Status::format_error, what);
  }
  const int out_frames = static_cast<int>(last_frame) + 1;
  Motion motion{out_frames, J, std::vector<float>(static_cast<size_t>(out_frames) * J * 3)};
  for (int k = 0; k < out_frames; ++k) {
    const double s = k * src_fps / options.fps;
    const int i0 = std::min(static_cast<int>(std::floor(s)), n - 1);
    const int i1 = std::min(i0 + 1, n - 1);
    const double w = s - i0;
    for (int d = 0; d < J * 3; ++d) {
      const double a = mapped[static_cast<size_t>(i0) * J * 3 + d], b = mapped[static_cast<size_t>(i1) * J * 3 + d];
      motion.xyz[static_cast<size_t>(k) * J * 3 + d] = static_cast<float>(a + w * (b - a));
    }
  }
  if (options.canonicalize) canonicalize(motion, skeleton);
  return motion;
}

}  // namespace coamd::data
