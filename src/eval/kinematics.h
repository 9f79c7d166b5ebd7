// Kinematic statistics of motion clips: joint positions (T, 22, 3) in metres, Y up, the floor at
// y = 0, in the HumanML3D SMPL-22 joint order, at `fps` frames per second. Used to compare
// procedural motion with motion capture (`coamd synth-report`) and to judge generated motion
// (`coamd generate` / `coamd edit` print these measures of what they write, and `coamd edit`
// compares the mean joint speed at its seams): one definition of each measure for all of them.
//
// Definitions (differences along time, magnitudes of 3-D vectors, in SI units):
//   speed        |p[t+1] - p[t]| * fps                      (T-1 values per joint)
//   mean joint speed  per frame step t -> t+1, the mean of speed over the joints (T-1 values)
//   acceleration |p[t+1] - 2 p[t] + p[t-1]| * fps^2         (T-2 values per joint)
//   jerk         |p[t+2] - 3 p[t+1] + 3 p[t] - p[t-1]| * fps^3   (T-3 values per joint)
//   foot contact a foot is planted at frame t when its toe (or its ankle) is below
//                kContactToeHeight (kContactAnkleHeight) and that joint moves slower than
//                kContactSpeed (speed of the displacement t -> t+1; t-1 -> t at the last frame)
//   strike       a frame whose foot is planted and was not at the previous frame
//   step length  horizontal distance between the ankles at two consecutive strikes of opposite feet
//   cadence      steps per minute of a clip: (strikes - 1) * 60 * fps / (last strike - first strike)
//   clearance    the ankle's highest point during each swing bounded by contacts on both sides
//   strike knee  the knee's flexion at each strike, in degrees: the angle between hip -> knee and
//                knee -> ankle of the striking leg (0 straight)
//   skating      horizontal speed of a toe or ankle over frame steps that start and end within
//                kSkateHeight of that joint's lowest height in the clip (heights only, so that
//                no contact rule can hide a sliding foot; relative, so rigs with other ankle
//                heights compare)
//   penetration  frames with a joint below -kFloorTolerance; floating: frames whose lowest joint
//                is above kFloatHeight
//   bone length  |p[j] - p[parent j]| per frame; variation = max - min within the clip
//   spike        a frame step whose speed exceeds kSpikeMinSpeed and kSpikeRatio times the speed of
//                both neighbouring steps, for some joint (a joint that jumps for one frame)
#pragma once

#include <array>
#include <string>
#include <vector>

#include "data/motion.h"

namespace coamd::eval {

constexpr double kContactToeHeight = 0.05;    // m
constexpr double kContactAnkleHeight = 0.12;  // m
constexpr double kContactSpeed = 0.5;         // m/s
constexpr double kSkateHeight = 0.02;         // m
constexpr double kSkateSpeed = 0.2;           // m/s: a low foot joint moving faster slides
constexpr double kFloorTolerance = 0.01;      // m
constexpr double kFloatHeight = 0.05;         // m
constexpr double kSpikeRatio = 3.0;
constexpr double kSpikeMinSpeed = 0.5;        // m/s

constexpr int kFootAnkle[2] = {7, 8}, kFootToe[2] = {10, 11};  // left, right
constexpr int kLegHip[2] = {1, 2}, kLegKnee[2] = {4, 5};

// Per-frame magnitudes of the n-th time difference (n = 1: speed, 2: acceleration, 3: jerk) of one
// joint, in m/s^n. Empty when the clip has at most n frames.
std::vector<double> joint_derivative(const data::Motion& m, int joint, int order, double fps);

// Foot contacts per frame: [frame] -> {left, right}.
std::vector<std::array<bool, 2>> foot_contacts(const data::Motion& m, double fps);

// Everything measured on one clip; samples are kept so that several clips can be pooled.
struct ClipKinematics {
  int frames = 0;
  std::vector<std::vector<double>> speed, accel, jerk;  // [joint][sample]
  std::vector<double> mean_joint_speed;                 // m/s, [frame step]
  std::vector<std::array<bool, 2>> contact;             // [frame]
  std::vector<double> step_lengths;                     // m, one per step
  double cadence = -1;                                  // steps/min, -1 with fewer than 2 strikes
  std::vector<double> clearances;                       // m, one per complete swing
  std::vector<double> strike_knees;                     // degrees, one per strike
  std::vector<double> skate_speeds;                     // m/s, one per low joint and frame step
  int penetrating_frames = 0, floating_frames = 0;
  double max_penetration = 0;                           // m, >= 0
  double bone_variation = 0;                            // m, largest over the bones
  int spike_frames = 0;                                 // frame steps with a one-frame spike
  int spike_candidates = 0;                             // frame steps with two neighbours
};

// Format error unless the motion is (T >= 1, 22, 3).
ClipKinematics clip_kinematics(const data::Motion& m, double fps = 20.0);

// The seam before `frame` of a motion whose frames from `frame` on were made apart from those
// before it (an edit's boundary between kept and regenerated frames):
//   position  mean over joints of |p[f] - p[f-1]|                          (m, the step across it)
//   velocity  mean over joints of |(p[f+1] - p[f]) - (p[f-1] - p[f-2])| * fps   (m/s, the change
//             of velocity from the step before the boundary step to the step after it)
// Status::invalid_argument unless 2 <= frame <= frames - 2.
struct SeamJump {
  double position = 0, velocity = 0;
};
SeamJump seam_jump(const data::Motion& m, int frame, double fps);

// Linear-interpolation percentile (q in [0, 100]) of the values; NaN when empty.
double percentile(std::vector<double> values, double q);
// The mean of the values, and the share of them above `threshold`; NaN when empty.
double mean_of(const std::vector<double>& values);
double share_above(const std::vector<double>& values, double threshold);

// Several clips pooled: per joint, the samples of every clip together.
struct KinematicsPool {
  int clips = 0;
  int64_t frames = 0;
  std::vector<std::vector<double>> speed, accel, jerk;  // [joint][sample]
  std::vector<double> step_lengths, cadences, clearances, strike_knees, skate_speeds, bone_variations;
  int64_t penetrating_frames = 0, floating_frames = 0, spike_frames = 0, spike_candidates = 0;
  double max_penetration = 0;
  void add(const ClipKinematics& k);
};

}  // namespace coamd::eval
