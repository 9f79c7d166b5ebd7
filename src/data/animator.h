// Procedural motion on the SMPL-22 skeleton (HumanML3D joint order, Y up, metres, 20 fps, the
// subject's left = +X, facing +Z at frame 0), 1..3 actions per clip on a body with per-clip
// proportions and gait style. Locomotion (every run of consecutive gaits) and jumps are solved as a
// whole: footsteps, heel-to-toe roll, swings continuous in position and velocity through every
// contact change, a pelvis that follows the steps, legs by IK. Other actions are per-joint
// rotations from an action library by forward kinematics, their feet planted by solving the root
// translation from the stance foot, cross-faded over 0.4 s. Deterministic: a clip depends only on
// (seed, clip index).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "data/motion.h"

namespace coamd::data {

enum class SynthAction : int {
  walk_forward, walk_backward, walk_sideways, walk_circle, turn, jog, run, jump, jump_forward, hop,
  squat, sit_stand, kick, punch, wave, raise, clap, bow, spin, side_step, stretch, pick_up, throw_,
  count
};
constexpr int kSynthActionCount = static_cast<int>(SynthAction::count);

// Which limb or direction an action uses: left/right (= the subject's), both (wave, raise, punch).
enum class Side : int { left, right, both };
const char* side_name(Side side);  // "left", "right", "both"
bool can_use_both(SynthAction kind);  // whether Side::both is one of the action's sides

// One action of a clip: the kind, its side, where it sits in the clip (seconds) and its own
// variation (values in [0, 1) that each action maps to amplitudes, speeds and counts).
struct ActionInstance {
  SynthAction kind = SynthAction::walk_forward;
  Side side = Side::left;
  double start = 0, duration = 0;
  std::array<double, 8> vary{};
};

struct SynthOptions {
  int min_frames = 40;
  int max_frames = 196;
};

struct SynthClip {
  Motion motion;                              // [frames, 22, 3]
  std::vector<ActionInstance> actions;        // in time order
  std::vector<std::array<bool, 2>> contact;   // per frame: left, right foot planted
};

// The clip `index` of the dataset `seed`.
SynthClip synthesize_clip(uint64_t seed, uint64_t index, const SynthOptions& options = {});

// Animates given actions (back to back from their start times) for `frames` frames on a body drawn
// from `body_seed` (bone lengths, small sway).
SynthClip animate_actions(const std::vector<ActionInstance>& actions, int frames, uint64_t body_seed);

// Action names as the ground-truth labels use them ("walk forward", "wave left hand", ...); an
// action gives one or two labels (sit_stand gives "sit down" and "stand up").
std::vector<std::string> action_labels(const ActionInstance& action);
// Every label the synthesizer can produce, in a fixed order.
const std::vector<std::string>& synth_label_names();
// The verb phrase the label extractor should find for a label: its words as lemmas, reduced to
// the verb and its direction / body-part / particle words ("walk in circle" -> "walk circle").
std::string synth_label_key(const std::string& label);

// The unit seed of clip `index` of dataset `seed` (splitmix64 of both), shared with the captions.
uint64_t clip_seed(uint64_t seed, uint64_t index);

// Height of the toe joints above the floor when a foot is planted flat.
constexpr double kToeClearance = 0.01;

}  // namespace coamd::data
