#include "eval/ae_eval.h"

#include <cmath>
#include <cstdio>
#include <map>
#include <sstream>

#include "data/motion_split.h"
#include "train/ae_checkpoint.h"

namespace coamd::eval {
namespace {

double distance(const float* a, const float* b) {
  const double dx = a[0] - b[0], dy = a[1] - b[1], dz = a[2] - b[2];
  return std::sqrt(dx * dx + dy * dy + dz * dz);
}

struct Clip {
  const float* truth;  // [frames, J, 3] metres
  int frames;          // cropped to a multiple of 4
};

}  // namespace

ReconstructionErrors::ReconstructionErrors(std::vector<int> bone_ref)
    : bone_ref_(std::move(bone_ref)), joint_(bone_ref_.size(), 0.0) {}

void ReconstructionErrors::add(const float* pred, const float* truth, int frames) {
  const int J = static_cast<int>(bone_ref_.size());
  // The difference of two joints of a pose (a bone, or one joint across consecutive frames).
  auto difference = [](const float* pose, int a, int b, float* out) {
    for (int c = 0; c < 3; ++c) out[c] = pose[3 * a + c] - pose[3 * b + c];
  };
  for (int t = 0; t < frames; ++t) {
    const float* p = pred + size_t(t) * J * 3;
    const float* g = truth + size_t(t) * J * 3;
    for (int j = 0; j < J; ++j) {
      joint_[j] += distance(p + 3 * j, g + 3 * j);
      float dp[3], dg[3];
      if (bone_ref_[j] != j) {
        difference(p, j, bone_ref_[j], dp);
        difference(g, j, bone_ref_[j], dg);
        bone_ += distance(dp, dg);
        ++bones_;
      }
      if (t > 0) {  // index j - J of this frame is joint j of the previous one
        difference(p, j, j - J, dp);
        difference(g, j, j - J, dg);
        motion_ += distance(dp, dg);
        ++motions_;
      }
    }
  }
  frames_ += frames;
}

std::vector<double> ReconstructionErrors::per_joint_mm() const {
  std::vector<double> out(joint_.size());
  for (size_t j = 0; j < out.size(); ++j) out[j] = 1000.0 * joint_[j] / std::max<int64_t>(1, frames_);
  return out;
}

double ReconstructionErrors::mpjpe_mm() const {
  double sum = 0;
  for (double e : per_joint_mm()) sum += e;
  return sum / std::max<size_t>(1, joint_.size());
}

double ReconstructionErrors::bone_mm() const { return 1000.0 * bone_ / std::max<int64_t>(1, bones_); }
double ReconstructionErrors::motion_mm() const { return 1000.0 * motion_ / std::max<int64_t>(1, motions_); }

double mpjpe_mm(const float* pred, const float* truth, int first, int last, int J) {
  double sum = 0;
  for (int t = first; t < last; ++t)
    for (int j = 0; j < J; ++j) sum += distance(pred + (size_t(t) * J + j) * 3, truth + (size_t(t) * J + j) * 3);
  return 1000.0 * sum / (std::max(1, last - first) * double(J));
}

AeEvalReport evaluate_autoencoder(Context& ctx, const AeEvalOptions& o) {
  require(o.batch > 0 && o.pad_to > 0 && o.pad_to % 4 == 0,
          "eval ae: batch must be positive and pad_to a positive multiple of 4");
  const train::AeCheckpoint ckpt = train::read_ae_checkpoint(o.checkpoint);
  auto ae = train::load_autoencoder(ctx, ckpt, o.ema);
  const data::Dataset dataset = data::load_motion_split(o.data_dir, o.split, o.limit);
  require(dataset.skeleton && dataset.skeleton->num_joints() == ckpt.config.joints,
          "eval ae: the dataset's skeleton does not match the checkpoint's model");
  const int J = ckpt.config.joints, F = ckpt.config.dims();
  const std::vector<int>& bone_ref = dataset.skeleton->bone_ref;

  std::vector<Clip> clips;
  for (const data::Entry& e : dataset.entries) {
    const int frames = e.frames / 4 * 4;
    if (frames < 4) continue;
    clips.push_back({dataset.clips[e.clip].xyz.data() + size_t(e.start) * F, frames});
  }
  require(!clips.empty(), "eval ae: no clips in split '" + o.split + "' of '" + o.data_dir + "'");

  // Encodes clips (zero-padded to `frames` in normalised space) and returns the de-normalised
  // reconstructions [n, frames, F].
  auto reconstruct = [&](const std::vector<const Clip*>& batch, int frames) {
    const int n = static_cast<int>(batch.size());
    std::vector<float> x(size_t(n) * frames * F, 0.0f);
    std::vector<int> lengths(n);
    for (int b = 0; b < n; ++b) {
      float* dst = x.data() + size_t(b) * frames * F;
      std::copy_n(batch[b]->truth, size_t(batch[b]->frames) * F, dst);
      data::normalize(ckpt.stats, dst, batch[b]->frames);
      lengths[b] = batch[b]->frames;
    }
    const Tensor input = make_tensor(ctx, {n, frames, F}, "eval.x");
    upload(ctx, input, x);
    std::vector<float> y = download(ctx, ae->decode_forward(ae->encode_forward(input, lengths, false, 0), false, 0));
    data::denormalize(ckpt.stats, y.data(), int64_t(n) * frames);
    return y;
  };

  ReconstructionErrors errors(bone_ref), baseline(bone_ref);
  std::vector<float> mean_poses;  // the training mean pose at every frame
  std::map<int, std::vector<const Clip*>> by_length;
  for (const Clip& c : clips) by_length[c.frames].push_back(&c);
  std::map<const Clip*, std::pair<double, double>> alone_tail;  // last 4 / 8 frames, mm
  for (const auto& [frames, group] : by_length)
    for (size_t first = 0; first < group.size(); first += o.batch) {
      const std::vector<const Clip*> batch(group.begin() + first,
                                           group.begin() + std::min(group.size(), first + o.batch));
      const std::vector<float> y = reconstruct(batch, frames);
      for (size_t b = 0; b < batch.size(); ++b) {
        const float* pred = y.data() + b * frames * F;
        errors.add(pred, batch[b]->truth, frames);
        for (int t = static_cast<int>(mean_poses.size()) / F; t < frames; ++t)
          mean_poses.insert(mean_poses.end(), ckpt.stats.mean.begin(), ckpt.stats.mean.end());
        baseline.add(mean_poses.data(), batch[b]->truth, frames);
        alone_tail[batch[b]] = {mpjpe_mm(pred, batch[b]->truth, frames - 4, frames, J),
                                mpjpe_mm(pred, batch[b]->truth, frames - 8, frames, J)};
      }
    }

  AeEvalReport r;
  r.clips = static_cast<int>(clips.size());
  r.skipped = static_cast<int>(dataset.report.skipped.size());
  r.frames = errors.frames();
  r.per_joint_mm = errors.per_joint_mm();
  r.mpjpe_mm = errors.mpjpe_mm();
  r.bone_mm = errors.bone_mm();
  r.motion_mm = errors.motion_mm();
  r.mean_pose_mpjpe_mm = baseline.mpjpe_mm();

  // Padding corruption: the same clips zero-padded to pad_to frames in one batch shape.
  std::vector<const Clip*> short_clips;
  for (const Clip& c : clips)
    if (c.frames >= 8 && c.frames <= o.pad_to - 8) short_clips.push_back(&c);
  double sums[4] = {0, 0, 0, 0};
  for (size_t first = 0; first < short_clips.size(); first += o.batch) {
    const std::vector<const Clip*> batch(short_clips.begin() + first,
                                         short_clips.begin() + std::min(short_clips.size(), first + o.batch));
    const std::vector<float> y = reconstruct(batch, o.pad_to);
    for (size_t b = 0; b < batch.size(); ++b) {
      const float* pred = y.data() + b * size_t(o.pad_to) * F;
      const int L = batch[b]->frames;
      sums[0] += alone_tail[batch[b]].first;
      sums[1] += mpjpe_mm(pred, batch[b]->truth, L - 4, L, J);
      sums[2] += alone_tail[batch[b]].second;
      sums[3] += mpjpe_mm(pred, batch[b]->truth, L - 8, L, J);
    }
  }
  r.padded_clips = static_cast<int>(short_clips.size());
  r.pad_to = o.pad_to;
  const double n = std::max<size_t>(1, short_clips.size());
  r.last4_alone_mm = sums[0] / n;
  r.last4_padded_mm = sums[1] / n;
  r.last8_alone_mm = sums[2] / n;
  r.last8_padded_mm = sums[3] / n;
  return r;
}

std::string format_report(const AeEvalReport& r, const std::vector<std::string>& names) {
  std::ostringstream out;
  char line[256];
  std::snprintf(line, sizeof line, "clips %d, frames %lld, skipped %d unreadable\n", r.clips,
                static_cast<long long>(r.frames), r.skipped);
  out << line;
  std::snprintf(line, sizeof line,
                "MPJPE %.2f mm (mean-pose baseline %.2f mm); bone error %.2f mm; motion error %.3f mm/frame\n",
                r.mpjpe_mm, r.mean_pose_mpjpe_mm, r.bone_mm, r.motion_mm);
  out << line << "per-joint MPJPE (mm):\n";
  for (size_t j = 0; j < r.per_joint_mm.size(); ++j) {
    std::snprintf(line, sizeof line, "  %-12s %8.2f\n", j < names.size() ? names[j].c_str() : "?",
                  r.per_joint_mm[j]);
    out << line;
  }
  std::snprintf(line, sizeof line,
                "padding corruption (%d clips zero-padded to %d frames): last 4 frames %.2f mm alone vs "
                "%.2f mm padded; last 8 frames %.2f mm alone vs %.2f mm padded\n",
                r.padded_clips, r.pad_to, r.last4_alone_mm, r.last4_padded_mm, r.last8_alone_mm,
                r.last8_padded_mm);
  out << line;
  return out.str();
}

nlohmann::json json_report(const AeEvalReport& r, const std::vector<std::string>& joint_names) {
  nlohmann::json per_joint = nlohmann::json::object();
  for (size_t j = 0; j < r.per_joint_mm.size(); ++j)
    per_joint[j < joint_names.size() ? joint_names[j] : std::to_string(j)] = r.per_joint_mm[j];
  return {{"clips", r.clips},
          {"skipped", r.skipped},
          {"frames", r.frames},
          {"mpjpe_mm", r.mpjpe_mm},
          {"per_joint_mm", per_joint},
          {"bone_mm", r.bone_mm},
          {"motion_mm", r.motion_mm},
          {"mean_pose_mpjpe_mm", r.mean_pose_mpjpe_mm},
          {"padding",
           {{"pad_to", r.pad_to},
            {"clips", r.padded_clips},
            {"last4_alone_mm", r.last4_alone_mm},
            {"last4_padded_mm", r.last4_padded_mm},
            {"last8_alone_mm", r.last8_alone_mm},
            {"last8_padded_mm", r.last8_padded_mm}}}};
}

}  // namespace coamd::eval
