#include "generate/edit.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "data/skeleton.h"
#include "eval/kinematics.h"
#include "generate/pipeline.h"
#include "runtime/error.h"

namespace coamd::generate {

EditMode edit_mode_by_name(const std::string& name) {
  if (name == "inpaint") return EditMode::inpaint;
  if (name == "outpaint") return EditMode::outpaint;
  if (name == "prefix") return EditMode::prefix;
  if (name == "suffix") return EditMode::suffix;
  fail(Status::invalid_argument, "edit: unknown mode '" + name + "' (inpaint, outpaint, prefix or suffix)");
}

std::vector<uint8_t> edit_tokens(EditMode mode, int L) {
  require(L >= 1, "edit_tokens: the motion has no whole token");
  const int q = L / 4, h = L / 2;
  std::vector<uint8_t> e(L, 0);
  for (int l = 0; l < L; ++l) {
    switch (mode) {
      case EditMode::inpaint: e[l] = l >= q && l < L - q; break;
      case EditMode::outpaint: e[l] = l < q || l >= L - q; break;
      case EditMode::prefix: e[l] = l >= h; break;
      case EditMode::suffix: e[l] = l < h; break;
    }
  }
  return e;
}

std::vector<uint8_t> edit_tokens_for_ranges(const std::string& ranges, double fps, int L) {
  std::vector<uint8_t> e(L, 0);
  std::stringstream list(ranges);
  std::string item;
  const double duration = 4.0 * L / fps;
  auto seconds = [&](std::string s) {
    if (!s.empty() && s.back() == 's') s.pop_back();
    size_t used = 0;
    double v = 0;
    try {
      v = std::stod(s, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    require(used == s.size() && used > 0 && std::isfinite(v),
            "edit: '" + item + "' is not a range of seconds like 1.5s-3.0s");
    return v;
  };
  while (std::getline(list, item, ',')) {
    const size_t dash = item.find('-', 1);
    require(dash != std::string::npos, "edit: '" + item + "' is not a range of seconds like 1.5s-3.0s");
    const double a = seconds(item.substr(0, dash)), b = seconds(item.substr(dash + 1));
    char length[32];
    std::snprintf(length, sizeof length, "%g", duration);
    require(a >= 0 && b > a && a < duration,
            "edit: range '" + item + "' must satisfy 0 <= start < end and start < the motion's " + length + " s");
    const int first = static_cast<int>(std::floor(a * fps / 4)),
              last = std::min(L, static_cast<int>(std::ceil(b * fps / 4)));
    for (int l = first; l < last; ++l) e[l] = 1;
  }
  require(std::count(e.begin(), e.end(), 1) > 0, "edit: no range given in '" + ranges + "'");
  return e;
}

std::vector<uint8_t> edit_region(const data::Motion& motion, const std::string& mode, const std::string& ranges,
                                 double fps) {
  require(mode.empty() != ranges.empty(), "edit: give an edit mode or time ranges");
  const int tokens = motion.frames / 4;
  require(tokens >= 1 && tokens * 4 <= kMaxFrames, "edit: the motion has " + std::to_string(motion.frames) +
                                                       " frames; editing takes 4 to " + std::to_string(kMaxFrames));
  return mode.empty() ? edit_tokens_for_ranges(ranges, fps, tokens) : edit_tokens(edit_mode_by_name(mode), tokens);
}

void meet_kept_frames(const data::Motion& decoded, const std::vector<uint8_t>& edited, data::Motion& out) {
  const int L = static_cast<int>(edited.size()), frames = 4 * L, dims = out.joints * 3;
  require(decoded.frames == frames && decoded.joints == out.joints && out.frames >= frames,
          "meet_kept_frames: " + std::to_string(decoded.frames) + " decoded frames of " +
              std::to_string(decoded.joints) + " joints for " + std::to_string(L) + " tokens of a " +
              std::to_string(out.frames) + "-frame motion of " + std::to_string(out.joints) + " joints");
  // The floor the input stands on: y = 0, or its lowest joint where it goes lower.
  double floor = 0;
  for (size_t k = 1; k < out.xyz.size(); k += 3) floor = std::min(floor, double(out.xyz[k]));
  for (int l0 = 0; l0 < L;) {
    if (!edited[l0]) {
      ++l0;
      continue;
    }
    int l1 = l0;
    while (l1 < L && edited[l1]) ++l1;
    const int a = 4 * l0, b = 4 * l1;  // the run's frames [a, b); its anchors a - 1 and b
    const bool left = a > 0, right = b < frames;
    for (int t = a; t < b; ++t) {
      // Weight of the right anchor: 0 at frame a - 1, 1 at frame b.
      const double w = !right ? 0.0 : !left ? 1.0 : double(t - (a - 1)) / double(b - (a - 1));
      for (int i = 0; i < dims; ++i) {
        double shift = 0;
        if (left) shift += (1 - w) * (double(out.xyz[size_t(a - 1) * dims + i]) - decoded.xyz[size_t(a - 1) * dims + i]);
        if (right) shift += w * (double(out.xyz[size_t(b) * dims + i]) - decoded.xyz[size_t(b) * dims + i]);
        out.xyz[size_t(t) * dims + i] = static_cast<float>(decoded.xyz[size_t(t) * dims + i] + shift);
      }
      float* frame = &out.xyz[size_t(t) * dims];
      double lowest = frame[1];
      for (int j = 1; j < out.joints; ++j) lowest = std::min(lowest, double(frame[3 * j + 1]));
      if (lowest < floor)  // the whole pose up, so that it keeps its shape
        for (int j = 0; j < out.joints; ++j) frame[3 * j + 1] = static_cast<float>(frame[3 * j + 1] + (floor - lowest));
    }
    l0 = l1;
  }
}

std::vector<EditResult> edit_motions(Context& ctx, const Models& m, const std::vector<EditRequest>& edits,
                                     const GenerateOptions& options, int max_tokens) {
  const int dims = m.ae.config().dims();
  std::vector<EditResult> results(edits.size());
  std::vector<Request> requests;
  for (size_t i = 0; i < edits.size(); ++i) {
    const data::Motion& motion = *edits[i].motion;
    const std::vector<uint8_t>& edited = edits[i].edited;
    const std::string what = edits.size() > 1 ? "edit (motion " + std::to_string(i + 1) + ")" : "edit";
    require(motion.joints * 3 == dims, what + ": the motion has " + std::to_string(motion.joints) +
                                           " joints, the autoencoder " + std::to_string(dims / 3));
    const int L = motion.frames / 4;
    require(L >= 1 && L <= max_tokens, what + ": the motion has " + std::to_string(motion.frames) +
                                           " frames; editing needs 4 to " + std::to_string(4 * max_tokens));
    require(edited.size() == size_t(L), what + ": the edit mask has " + std::to_string(edited.size()) + " flags for " +
                                            std::to_string(L) + " tokens");
    const int frames = 4 * L;
    std::vector<float> x(motion.xyz.begin(), motion.xyz.begin() + size_t(frames) * dims);
    data::normalize(m.ae_stats, x.data(), frames);
    const Tensor x_dev = make_tensor(ctx, {1, frames, dims}, "edit.motion");
    upload(ctx, x_dev, x);
    results[i].given = download(ctx, m.ae.encode_forward(x_dev, {frames}, false, 0));
    results[i].edited = edited;
    requests.push_back({edits[i].text, L, results[i].given, edited});
  }
  // Cleaned after the kept frames are back, so that the clean-up leaves them as they are.
  GenerateOptions raw = options;
  raw.cleanup = false;
  std::vector<Sample> samples = generate(ctx, m, requests, raw, max_tokens);
  const double fps = data::smpl22().fps;
  for (size_t i = 0; i < edits.size(); ++i) {
    const data::Motion& motion = *edits[i].motion;
    EditResult& r = results[i];
    const std::vector<uint8_t>& edited = r.edited;
    const int L = motion.frames / 4, frames = 4 * L;
    r.latents = std::move(samples[i].latents);
    r.scores = std::move(samples[i].scores);
    r.motion = motion;
    meet_kept_frames(samples[i].motion, edited, r.motion);
    if (options.cleanup) {
      std::vector<uint8_t> kept(motion.frames, 1);
      for (int t = 0; t < frames; ++t) kept[t] = !edited[t / 4];
      r.cleanup = clean_motion(r.motion, fps, kept);  // bones as the kept frames
    }
    const std::vector<double> speeds = eval::clip_kinematics(r.motion, fps).mean_joint_speed;
    r.typical_speed = eval::percentile(eval::clip_kinematics(motion, fps).mean_joint_speed, 50);
    for (int l = 1; l < L; ++l)
      if (edited[l] != edited[l - 1]) r.seams.push_back({4 * l, speeds[4 * l - 1]});
    // The first frame past the last whole token is kept too.
    if (edited[L - 1] && frames < motion.frames) r.seams.push_back({frames, speeds[frames - 1]});
  }
  return results;
}

EditResult edit_motion(Context& ctx, const Models& m, const data::Motion& motion, const std::string& text,
                       const std::vector<uint8_t>& edited, const GenerateOptions& options, int max_tokens) {
  return std::move(edit_motions(ctx, m, {{&motion, text, edited}}, options, max_tokens).front());
}

}  // namespace coamd::generate
