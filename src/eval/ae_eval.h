// Evaluation of a trained autoencoder on a split: per-joint MPJPE in millimetres of the
// de-normalised reconstructions (every clip encoded alone, cropped to a multiple of 4 frames),
// the errors of the bone and motion streams in metric space, the mean-pose baseline, and the
// padding corruption of a non-causal AE: the MPJPE of a clip's last 4 / 8 frames when it is
// encoded zero-padded to `pad_to` frames against when it is encoded alone.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "runtime/context.h"

namespace coamd::eval {

struct AeEvalOptions {
  std::string data_dir;
  std::string checkpoint;
  std::string split = "test";
  int limit = 0;       // > 0: only the first `limit` ids of the split
  int batch = 32;
  int pad_to = 196;    // frames of the padded encoding (the longest motion used by the generator)
  bool ema = true;     // use the checkpoint's EMA parameters when it has them
};

struct AeEvalReport {
  int clips = 0;
  int skipped = 0;                    // unreadable clips or caption lines the loader left out
  int64_t frames = 0;
  double mpjpe_mm = 0;                // mean over frames and joints
  std::vector<double> per_joint_mm;   // [joints]
  double bone_mm = 0;                 // mean |bone_pred - bone_true| over the non-zero bones
  double motion_mm = 0;               // mean |v_pred - v_true| of frame-to-frame displacements
  double mean_pose_mpjpe_mm = 0;      // baseline: the training mean pose at every frame
  int pad_to = 0;
  int padded_clips = 0;               // clips with at least 8 frames of padding at pad_to
  double last4_alone_mm = 0, last4_padded_mm = 0, last8_alone_mm = 0, last8_padded_mm = 0;
};

AeEvalReport evaluate_autoencoder(Context& ctx, const AeEvalOptions& options);

// Error sums over reconstructed clips of positions [frames, joints, 3] in metres; the means are
// in millimetres. Bones are P_j - P_bone_ref(j) (self-referring joints skipped), motion the
// frame-to-frame displacement.
class ReconstructionErrors {
 public:
  explicit ReconstructionErrors(std::vector<int> bone_ref);
  void add(const float* pred, const float* truth, int frames);
  double mpjpe_mm() const;
  std::vector<double> per_joint_mm() const;
  double bone_mm() const;
  double motion_mm() const;
  int64_t frames() const { return frames_; }

 private:
  std::vector<int> bone_ref_;
  std::vector<double> joint_;
  double bone_ = 0, motion_ = 0;
  int64_t frames_ = 0, bones_ = 0, motions_ = 0;
};

// MPJPE in millimetres of frames [first, last) of one clip.
double mpjpe_mm(const float* pred, const float* truth, int first, int last, int joints);

// A readable multi-line summary (the CLI prints it).
std::string format_report(const AeEvalReport& report, const std::vector<std::string>& joint_names);
// Every number of the report (per-joint errors by joint name), for `coamd eval ae --json`.
nlohmann::json json_report(const AeEvalReport& report, const std::vector<std::string>& joint_names);

}  // namespace coamd::eval
