// The default model compiled into the library (model/, trained by tools/train_default_model.sh):
// it recognises procedural test clips, and what it generates has steady bones, feet on the floor and
// does what simple prompts say, by the features of eval/action_features.h and eval/kinematics.h.
// Skipped, visibly, in a build without a default model.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "data/synth.h"
#include "eval/action_features.h"
#include "eval/kinematics.h"
#include "eval/recognition.h"
#include "generate/bundle.h"
#include "generate/generate.h"
#include "op_test.h"
#include "scratch.h"

namespace coamd::test {
namespace {

// The recipe's dataset (tools/train_default_model.sh): its test split was held out of training.
constexpr int kRecipeClips = 2000;
constexpr uint64_t kRecipeSeed = 1;

// Stated accuracy and motion bounds. Measured on the shipped model (model/README.md, F16, its
// bundled CFG scale 2): top-1 0.883 on the 300 test clips; over gtest seeds 1..40 "walks forward"
// travelled 3.0-5.9 m in 4 s with the wrists within 0.12 m of their start (0.22 m over seeds
// 41..260, and 0.40 m once at a time-drawn seed); "raises the left hand" lifted the left wrist
// 0.80-1.10 m and the right one 0.20 m at most, "... the right hand" the right wrist 0.70-1.13 m
// and the left one 0.13 m at most; a raise drifted 0.14 m at most; at most 2 of 80 frames floated.
// After the clean-up (generate/cleanup.h) bones vary 0.0000 m and at most 4 % of a raise's low
// foot steps skate.
constexpr double kMinTop1 = 0.80;
constexpr double kMinWalkForward = 1.0;     // m travelled by the pelvis in 4 s of "walks forward"
constexpr double kMaxIdleLift = 0.45;       // m a wrist rises when the prompt does not ask
constexpr double kMinHandLift = 0.55;       // m the named wrist rises
constexpr double kMaxOtherHandLift = 0.35;  // m the other wrist rises: it must not follow the named one
constexpr double kMaxStandingTravel = 0.5;  // m a raise prompt may drift
constexpr double kMaxBoneVariation = 0.001; // m, largest max - min of a bone within a motion (cleaned)
constexpr double kMaxStandingSkating = 0.10; // share of low foot steps over eval::kSkateSpeed in a raise
constexpr double kMaxOffFloorShare = 0.20;  // frames floating or penetrating

class DefaultModel : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!generate::has_default_bundle()) GTEST_SKIP() << "this build has no default model (model/*.safetensors)";
  }
};

TEST_F(DefaultModel, RecognisesHeldOutProceduralClips) {
  ScratchDir dir("default-model");
  data::SynthDatasetOptions synth;
  synth.out = (dir.path() / "synth").string();
  synth.clips = kRecipeClips;
  synth.seed = kRecipeSeed;
  data::write_synth_dataset(synth);
  eval::MarEvalOptions o;
  o.data_dir = synth.out;
  o.split = "test";
  const eval::MarEvalReport r = eval::evaluate_recognizer(ctx(), o);
  std::printf("default model: top-1 %.3f (J only %.3f, chance %.3f) on %d test clips\n", r.top1_fused, r.top1_joint,
              r.chance_top1, r.labelled);
  EXPECT_GE(r.top1_fused, kMinTop1);
}

TEST_F(DefaultModel, GeneratedMotionsDoWhatThePromptsSay) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("generation seed " + std::to_string(seed));
  const auto loaded = generate::load_bundle(ctx(), {});
  generate::GenerateOptions options;
  options.seed = seed;
  const std::vector<std::string> prompts = {"a person walks forward", "a person raises the left hand",
                                            "a person raises the right hand"};
  std::vector<generate::Request> requests;
  for (const auto& p : prompts) requests.push_back({p, 20, {}, {}});  // 80 frames: 4 s
  const auto samples = generate::generate(ctx(), loaded.models(), requests, options);
  ASSERT_EQ(samples.size(), prompts.size());
  std::vector<eval::ActionFeatures> f;
  for (size_t i = 0; i < samples.size(); ++i) {
    const data::Motion& m = samples[i].motion;
    f.push_back(eval::action_features(m));
    const eval::ClipKinematics k = eval::clip_kinematics(m);
    const double skating = eval::share_above(k.skate_speeds, eval::kSkateSpeed);
    std::printf("'%s': forward %.2f m, left %.2f m, turn %.0f deg, hands L %.2f R %.2f m, bones vary %.4f m, "
                "floating %d penetrating %d of %d frames, skating %.2f (the clean-up moved a bone's length up to %.3f m)\n",
                prompts[i].c_str(), f[i].forward_travel, f[i].left_travel, f[i].turn_degrees, f[i].left_hand_lift,
                f[i].right_hand_lift, k.bone_variation, k.floating_frames, k.penetrating_frames, m.frames, skating,
                samples[i].cleanup.bone_change);
    EXPECT_LE(k.bone_variation, kMaxBoneVariation) << prompts[i];
    if (i > 0) EXPECT_LE(skating, kMaxStandingSkating) << prompts[i];
    EXPECT_LE(k.floating_frames + k.penetrating_frames, kMaxOffFloorShare * m.frames) << prompts[i];
  }
  EXPECT_GE(f[0].forward_travel, kMinWalkForward);
  EXPECT_LE(std::max(f[0].left_hand_lift, f[0].right_hand_lift), kMaxIdleLift);
  EXPECT_GE(f[1].left_hand_lift, kMinHandLift);
  EXPECT_LE(f[1].right_hand_lift, kMaxOtherHandLift) << "the left-hand prompt raised the right hand too";
  EXPECT_GE(f[2].right_hand_lift, kMinHandLift);
  EXPECT_LE(f[2].left_hand_lift, kMaxOtherHandLift) << "the right-hand prompt raised the left hand too";
  for (int i : {1, 2}) EXPECT_LE(std::hypot(f[i].forward_travel, f[i].left_travel), kMaxStandingTravel) << prompts[i];
}

}  // namespace
}  // namespace coamd::test
