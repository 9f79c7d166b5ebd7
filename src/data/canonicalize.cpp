#include "data/canonicalize.h"

#include <cctype>
#include <cmath>
#include <limits>
#include <utility>

#include "runtime/error.h"

namespace coamd::data {
namespace {

bool is_letter(char c) { return std::isalpha(static_cast<unsigned char>(c)) != 0; }

}  // namespace

void put_on_floor(Motion& motion) {
  if (motion.xyz.empty()) return;
  float lowest = std::numeric_limits<float>::infinity();
  for (size_t i = 1; i < motion.xyz.size(); i += 3) lowest = std::min(lowest, motion.xyz[i]);
  for (size_t i = 1; i < motion.xyz.size(); i += 3) motion.xyz[i] -= lowest;
}

std::array<double, 2> facing_xz(const Motion& motion, int t, const Skeleton& skeleton) {
  check_motion(motion, skeleton, "facing_xz", false);
  require(t >= 0 && t < motion.frames, "facing_xz: frame " + std::to_string(t) + " is outside the clip");
  double across[3];
  for (int c = 0; c < 3; c += 2)
    across[c] = static_cast<double>(motion.at(t, skeleton.r_hip)[c]) - motion.at(t, skeleton.l_hip)[c] +
                motion.at(t, skeleton.r_shoulder)[c] - motion.at(t, skeleton.l_shoulder)[c];
  // forward = cross((0, 1, 0), across) = (across_z, 0, -across_x).
  const double fx = across[2], fz = -across[0];
  const double norm = std::hypot(fx, fz);
  if (!(norm > 1e-9)) fail(Status::numeric_error, "facing_xz: the hips and shoulders of frame " +
                                                       std::to_string(t) + " give no horizontal direction");
  return {fx / norm, fz / norm};
}

void canonicalize(Motion& motion, const Skeleton& skeleton) {
  check_motion(motion, skeleton, "canonicalize", false);
  put_on_floor(motion);
  const double root_x = motion.at(0, 0)[0], root_z = motion.at(0, 0)[2];
  const auto f = facing_xz(motion, 0, skeleton);
  // The rotation about Y taking f to +Z: x' = c x + s z, z' = -s x + c z with c = f_z, s = -f_x.
  const double c = f[1], s = -f[0];
  for (size_t i = 0; i < motion.xyz.size(); i += 3) {
    const double x = motion.xyz[i] - root_x, z = motion.xyz[i + 2] - root_z;
    motion.xyz[i] = static_cast<float>(c * x + s * z);
    motion.xyz[i + 2] = static_cast<float>(-s * x + c * z);
  }
}

void mirror(Motion& motion, const Skeleton& skeleton) {
  check_motion(motion, skeleton, "mirror", false);
  std::vector<float> frame(static_cast<size_t>(motion.joints) * 3);
  for (int t = 0; t < motion.frames; ++t) {
    std::copy_n(motion.at(t, 0), frame.size(), frame.begin());
    for (int j = 0; j < motion.joints; ++j) {
      const float* from = &frame[skeleton.mirror[j] * 3];
      float* to = motion.at(t, j);
      to[0] = -from[0];
      to[1] = from[1];
      to[2] = from[2];
    }
  }
}

std::string mirror_caption(const std::string& caption) {
  // Longest forms first so "counter-clockwise" is not read as "counter-" + "clockwise".
  static const std::pair<const char*, const char*> swaps[] = {
      {"counter-clockwise", "clockwise"}, {"anti-clockwise", "clockwise"}, {"counterclockwise", "clockwise"},
      {"anticlockwise", "clockwise"},     {"clockwise", "counterclockwise"}, {"leftwards", "rightwards"},
      {"rightwards", "leftwards"},        {"leftward", "rightward"},         {"rightward", "leftward"},
      {"left", "right"},                  {"right", "left"}};
  std::string out;
  size_t i = 0;
  while (i < caption.size()) {
    if (!is_letter(caption[i]) || (i > 0 && is_letter(caption[i - 1]))) {
      out += caption[i++];
      continue;
    }
    bool swapped = false;
    for (const auto& swap : swaps) {
      const std::string from = swap.first;
      if (caption.size() - i < from.size()) continue;
      bool match = true;
      for (size_t k = 0; k < from.size() && match; ++k)
        match = std::tolower(static_cast<unsigned char>(caption[i + k])) == from[k];
      if (!match || (i + from.size() < caption.size() && is_letter(caption[i + from.size()]))) continue;
      std::string to = swap.second;
      const bool upper_first = std::isupper(static_cast<unsigned char>(caption[i])) != 0;
      const bool all_upper = upper_first && from.size() > 1 && std::isupper(static_cast<unsigned char>(caption[i + 1]));
      for (size_t k = 0; k < to.size(); ++k)
        if (all_upper || (upper_first && k == 0)) to[k] = static_cast<char>(std::toupper(static_cast<unsigned char>(to[k])));
      out += to;
      i += from.size();
      swapped = true;
      break;
    }
    if (!swapped)
      while (i < caption.size() && is_letter(caption[i])) out += caption[i++];
  }
  return out;
}

}  // namespace coamd::data
