#include "data/bvh.h"

#include <Eigen/Geometry>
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

// In BvhChannel order.
const char* const channel_names[] = {"Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation"};

BvhChannel parse_channel(Tokens& in) {
  const int at = in.line();
  const std::string name = in.next();
  for (int i = 0; i < 6; ++i)
    if (name == channel_names[i]) return static_cast<BvhChannel>(i);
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

JointMap own_joint_map(const Bvh& bvh, const Skeleton& skeleton) {
  JointMap map;
  for (const auto& name : skeleton.joint_names)
    if (bvh.joint(name) < 0) return {};
  for (const auto& name : skeleton.joint_names) map.sources.push_back({name});
  return map;
}

// --- export ---------------------------------------------------------------------------------------
//
// Positions fix each bone's direction, not the rotation about it, so the rotations are chosen as:
// - pelvis and spine3 (three children each): the frame of their children, x from the right to the
//   left child, y towards the middle child (made orthogonal to x), z = x cross y (forward). The
//   rest offsets of the three children are their mean coordinates in that frame, so a rigid
//   layout (as SMPL's) is reproduced exactly.
// - a joint with one child: the smallest rotation, relative to the parent's frame, that turns the
//   rest bone (a T-pose direction times the mean length) onto the observed bone, i.e. no twist
//   about the bone. The child/sibling plane would also fix the twist, but it is undefined for a
//   straight limb (a common pose); zero twist is defined everywhere and keeps the rotation curves
//   smooth in an animation tool.
// - a leaf (feet, head, wrists): the parent's frame (nothing below it to place).
// Bone lengths are the means over the clip, so the round trip is exact up to their variation;
// with `stretch` each joint's position channels carry its frame's bone vector in the parent's
// frame (for a one-child parent: the rest direction times that frame's length).
namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;

// T-pose direction of the bone ending at `child` (left is +X, up +Y, forward +Z), for the bones
// whose parent has one child.
Vector3d rest_direction(const std::string& child) {
  if (child == "l_foot" || child == "r_foot") return Vector3d::UnitZ();
  if (child.compare(0, 2, "l_") == 0 && child != "l_knee" && child != "l_ankle") return Vector3d::UnitX();
  if (child.compare(0, 2, "r_") == 0 && child != "r_knee" && child != "r_ankle") return -Vector3d::UnitX();
  if (child == "l_knee" || child == "r_knee" || child == "l_ankle" || child == "r_ankle") return -Vector3d::UnitY();
  return Vector3d::UnitY();  // spine2, spine3, head
}

Vector3d point(const Motion& motion, int t, int j) {
  const float* p = motion.at(t, j);
  return {p[0], p[1], p[2]};
}

// The children of a joint with several: right, left and middle (mirror of itself).
struct Trio {
  int left = -1, right = -1, middle = -1;
};

Matrix3d trio_frame(const Motion& motion, int t, int joint, const Trio& trio) {
  const Vector3d x = (point(motion, t, trio.left) - point(motion, t, trio.right)).normalized();
  const Vector3d up = point(motion, t, trio.middle) - point(motion, t, joint);
  const Vector3d y = (up - up.dot(x) * x).normalized();
  Matrix3d frame;
  frame << x, y, x.cross(y);
  return frame;
}

// Angles (a, b, c) in degrees with R = Rz(a) Rx(b) Ry(c), b in [-90, 90].
Vector3d zxy_degrees(const Matrix3d& r) {
  const double b = std::asin(std::clamp(r(2, 1), -1.0, 1.0));
  double a, c;
  if (std::abs(r(2, 1)) < 1.0 - 1e-12) {
    a = std::atan2(-r(0, 1), r(1, 1));
    c = std::atan2(-r(2, 0), r(2, 2));
  } else {  // gimbal lock: only a + c (or a - c) is defined; put it all in a
    a = std::atan2(r(1, 0), r(0, 0));
    c = 0.0;
  }
  return Vector3d(a, b, c) * (180.0 / M_PI);
}

}  // namespace

Bvh motion_to_bvh(const Motion& motion, const Skeleton& skeleton, const BvhExportOptions& options) {
  require(skeleton.name == "smpl22", "motion_to_bvh: only the smpl22 skeleton is supported, not " + skeleton.name);
  check_motion(motion, skeleton, "motion_to_bvh");
  require(options.scale > 0.0 && options.fps > 0.0, "motion_to_bvh: scale and fps must be positive");
  const int J = skeleton.num_joints(), T = motion.frames;
  std::vector<std::vector<int>> children(J);
  for (int j = 1; j < J; ++j) children[skeleton.parents[j]].push_back(j);
  std::vector<Trio> trios(J);
  for (int j = 0; j < J; ++j) {
    if (children[j].size() < 2) continue;
    for (const int c : children[j]) {
      if (skeleton.mirror[c] == c) trios[j].middle = c;
      else if (skeleton.joint_names[c][0] == 'l') trios[j].left = c;
      else trios[j].right = c;
    }
    if (children[j].size() != 3 || trios[j].left < 0 || trios[j].right < 0 || trios[j].middle < 0)
      fail(Status::internal, "motion_to_bvh: joint " + skeleton.joint_names[j] + " lacks a left/right/middle child");
  }
  require(children[0].size() == 3, "motion_to_bvh: the root must have three children");

  // Rest offsets in metres, [joint] (the root's stays zero: its position channels replace it).
  std::vector<Vector3d> offset(J, Vector3d::Zero());
  for (int j = 1; j < J; ++j) {
    const int p = skeleton.parents[j];
    Vector3d sum = Vector3d::Zero();
    if (children[p].size() == 1) {
      for (int t = 0; t < T; ++t) sum.x() += (point(motion, t, j) - point(motion, t, p)).norm();
      offset[j] = sum.x() / T * rest_direction(skeleton.joint_names[j]);
    } else {
      for (int t = 0; t < T; ++t)
        sum += trio_frame(motion, t, p, trios[p]).transpose() * (point(motion, t, j) - point(motion, t, p));
      offset[j] = sum / T;
    }
  }

  Bvh bvh;
  bvh.frame_time = 1.0 / options.fps;
  bvh.frames = T;
  std::vector<int> bvh_index(J);
  // Depth-first, children in skeleton order: the order parse_bvh gives back.
  auto add = [&](auto&& self, int j, int parent) -> void {
    bvh_index[j] = static_cast<int>(bvh.joints.size());
    BvhJoint joint{skeleton.joint_names[j], parent, {}, {}, bvh.channels};
    for (int c = 0; c < 3; ++c) joint.offset[c] = offset[j][c] * options.scale;
    if (parent < 0 || options.stretch)
      joint.channels = {BvhChannel::x_position, BvhChannel::y_position, BvhChannel::z_position};
    joint.channels.insert(joint.channels.end(), {BvhChannel::z_rotation, BvhChannel::x_rotation, BvhChannel::y_rotation});
    bvh.channels += static_cast<int>(joint.channels.size());
    bvh.joints.push_back(joint);
    const int here = bvh_index[j];
    if (children[j].empty()) {
      // A leaf's end site continues its bone by half its length, so an animation tool draws it.
      const Vector3d end = 0.5 * offset[j] * options.scale;
      bvh.joints.push_back({joint.name + "/End Site", here, {end.x(), end.y(), end.z()}, {}, bvh.channels});
    }
    for (const int c : children[j]) self(self, c, here);
  };
  add(add, 0, -1);

  bvh.values.assign(static_cast<size_t>(T) * bvh.channels, 0.0);
  std::vector<Matrix3d> global(J);
  std::vector<Vector3d> previous(J, Vector3d::Zero());
  for (int t = 0; t < T; ++t) {
    double* values = bvh.values.data() + static_cast<size_t>(t) * bvh.channels;
    for (int j = 0; j < J; ++j) {  // skeleton order has parents first
      const int p = skeleton.parents[j];
      const Matrix3d parent = p < 0 ? Matrix3d::Identity() : global[p];
      if (children[j].size() > 1) {
        global[j] = trio_frame(motion, t, j, trios[j]);
      } else if (children[j].size() == 1) {
        const int c = children[j][0];
        const Vector3d rest = parent * offset[c].normalized();
        const Vector3d bone = point(motion, t, c) - point(motion, t, j);
        global[j] = bone.norm() > 1e-9
                        ? Matrix3d(Eigen::Quaterniond::FromTwoVectors(rest, bone).toRotationMatrix() * parent)
                        : parent;
      } else {
        global[j] = parent;
      }
      Vector3d angles = zxy_degrees(parent.transpose() * global[j]);
      // Unwrap against the previous frame so the curves have no 360-degree jumps.
      if (t > 0)
        for (int c = 0; c < 3; ++c) angles[c] += 360.0 * std::round((previous[j][c] - angles[c]) / 360.0);
      previous[j] = angles;
      const BvhJoint& joint = bvh.joints[bvh_index[j]];
      int channel = joint.first_channel;
      if (p < 0) {
        for (int c = 0; c < 3; ++c) values[channel++] = motion.at(t, j)[c] * options.scale;
      } else if (options.stretch) {
        const Vector3d local = parent.transpose() * (point(motion, t, j) - point(motion, t, p)) * options.scale;
        for (int c = 0; c < 3; ++c) values[channel++] = local[c];
      }
      for (int c = 0; c < 3; ++c) values[channel++] = angles[c];
    }
  }
  return bvh;
}

std::string format_bvh(const Bvh& bvh) {
  std::string out = "HIERARCHY\n";
  char number[64];
  auto append_offset = [&](const std::array<double, 3>& o, const std::string& indent) {
    // + 0.0 turns -0 (from negated axes) into 0.
    std::snprintf(number, sizeof number, "OFFSET %.6f %.6f %.6f\n", o[0] + 0.0, o[1] + 0.0, o[2] + 0.0);
    out += indent + number;
  };
  const int J = static_cast<int>(bvh.joints.size());
  auto write = [&](auto&& self, int j, int depth) -> void {
    const std::string indent(2 * depth, ' ');
    const BvhJoint& joint = bvh.joints[j];
    const size_t site = joint.name.rfind("/End Site");
    if (site != std::string::npos && site + 9 == joint.name.size()) {
      out += indent + "End Site\n" + indent + "{\n";
      append_offset(joint.offset, indent + "  ");
      out += indent + "}\n";
      return;
    }
    out += indent + (joint.parent < 0 ? "ROOT " : "JOINT ") + joint.name + "\n" + indent + "{\n";
    append_offset(joint.offset, indent + "  ");
    if (!joint.channels.empty()) {
      out += indent + "  CHANNELS " + std::to_string(joint.channels.size());
      for (const auto c : joint.channels) out += std::string(" ") + channel_names[static_cast<int>(c)];
      out += "\n";
    }
    for (int c = j + 1; c < J; ++c)
      if (bvh.joints[c].parent == j) self(self, c, depth + 1);
    out += indent + "}\n";
  };
  require(J > 0 && bvh.joints[0].parent < 0, "format_bvh: the hierarchy has no root");
  write(write, 0, 0);
  std::snprintf(number, sizeof number, "Frame Time: %.8f\n", bvh.frame_time);
  out += "MOTION\nFrames: " + std::to_string(bvh.frames) + "\n" + number;
  out.reserve(out.size() + bvh.values.size() * 12);
  for (int t = 0; t < bvh.frames; ++t) {
    for (int c = 0; c < bvh.channels; ++c) {
      std::snprintf(number, sizeof number, c ? " %.6f" : "%.6f", bvh.values[static_cast<size_t>(t) * bvh.channels + c]);
      out += number;
    }
    out += "\n";
  }
  return out;
}

void write_bvh(const std::string& path, const Bvh& bvh) { io::write_file_atomic(path, format_bvh(bvh)); }

}  // namespace coamd::data
