#include "eval/synth_report.h"

#include <cmath>
#include <cstdio>
#include <functional>
#include <map>
#include <vector>

#include "data/bandai.h"
#include "data/humanml3d.h"
#include "data/synth.h"
#include "eval/kinematics.h"
#include "runtime/error.h"

namespace coamd::eval {
namespace {

struct ActionMap {
  const char* synth_label;
  const char* bandai_content;
};
constexpr ActionMap kActions[] = {
    {"walk forward", "walk"},
    {"run", "run"},
    {"turn left", "walk-turn-left"},
    {"turn right", "walk-turn-right"},
    {"wave left hand", "wave-left-hand"},
    {"wave right hand", "wave-right-hand"},
    {"wave both hands", "wave-both-hands"},
    {"raise left hand", "raise-up-left-hand"},
    {"raise right hand", "raise-up-right-hand"},
    {"raise both hands", "raise-up-both-hands"},
};

struct JointGroup {
  const char* name;
  std::vector<int> joints;
};
const std::vector<JointGroup>& joint_groups() {
  static const std::vector<JointGroup> groups = {
      {"pelvis", {0}}, {"feet", {7, 8, 10, 11}}, {"wrists", {20, 21}}, {"head", {15}}};
  return groups;
}

std::vector<double> pooled(const std::vector<std::vector<double>>& per_joint, const std::vector<int>& joints) {
  std::vector<double> out;
  for (int j : joints) out.insert(out.end(), per_joint[j].begin(), per_joint[j].end());
  return out;
}

// Share of the pool's frames where some joint accelerates beyond that joint's limit.
double share_over(const KinematicsPool& pool, const std::vector<double>& limit) {
  if (pool.accel.empty() || pool.accel[0].empty()) return NAN;
  const size_t n = pool.accel[0].size();
  int64_t over = 0;
  for (size_t t = 0; t < n; ++t)
    for (size_t j = 0; j < limit.size(); ++j)
      if (pool.accel[j][t] > limit[j]) {
        ++over;
        break;
      }
  return static_cast<double>(over) / n;
}

std::string number(double v) {
  if (std::isnan(v)) return "-";
  char buf[32];
  const double a = std::abs(v);
  std::snprintf(buf, sizeof buf, a == 0 ? "0" : a >= 100 ? "%.0f" : a >= 10 ? "%.1f" : a >= 0.1 ? "%.3f" : "%.2g", v);
  return buf;
}

}  // namespace

std::string synth_report(const SynthReportOptions& options) {
  require(!options.data_dir.empty(), "synth-report: no --data directory");
  std::map<std::string, KinematicsPool> synth, real;
  {
    data::HumanML3DOptions load;
    load.split = "all";
    load.min_frames = 4;
    load.max_frames = 1 << 30;
    const auto dataset = data::load_humanml3d(options.data_dir, load);
    const auto labels = data::read_synth_labels(options.data_dir + "/labels.json");
    for (size_t c = 0; c < dataset.clips.size(); ++c) {
      const auto it = labels.find(dataset.clip_ids[c]);
      if (it == labels.end() || it->second.size() != 1) continue;
      synth[it->second[0]].add(clip_kinematics(dataset.clips[c], options.fps));
    }
  }
  if (!options.real_dir.empty()) {
    data::BandaiOptions load;
    load.split = "all";
    load.canonicalize = false;
    const auto dataset = data::load_bandai(options.real_dir, load);
    for (size_t c = 0; c < dataset.data.clips.size(); ++c) {
      const std::string& content = data::bandai_contents()[dataset.labels[c].content];
      for (const auto& a : kActions)
        if (content == a.bandai_content && dataset.data.clips[c].frames >= 4)
          real[a.synth_label].add(clip_kinematics(dataset.data.clips[c], options.fps));
    }
  }

  std::string out = "| action | statistic | procedural | real | ratio |\n|---|---|---|---|---|\n";
  auto row = [&](const std::string& action, const std::string& stat, double p, double r) {
    const double ratio = std::isnan(p) || std::isnan(r) || r == 0 ? NAN : p / r;
    out += "| " + action + " | " + stat + " | " + number(p) + " | " + number(r) + " | " + number(ratio) + " |\n";
  };
  const KinematicsPool empty;
  for (const auto& a : kActions) {
    const auto s_it = synth.find(a.synth_label), r_it = real.find(a.synth_label);
    if (s_it == synth.end() || (!options.real_dir.empty() && r_it == real.end())) continue;
    const KinematicsPool& s = s_it->second;
    const KinematicsPool& r = r_it == real.end() ? empty : r_it->second;
    const bool has_real = r.clips > 0;
    const std::string name = a.synth_label;
    auto both = [&](const std::string& stat, const std::function<double(const KinematicsPool&)>& f) {
      row(name, stat, f(s), has_real ? f(r) : NAN);
    };
    both("clips", [](const KinematicsPool& p) { return p.clips; });
    both("frames", [](const KinematicsPool& p) { return static_cast<double>(p.frames); });
    for (const auto& g : joint_groups()) {
      both(std::string("speed p95 ") + g.name + " (m/s)",
           [&](const KinematicsPool& p) { return percentile(pooled(p.speed, g.joints), 95); });
      both(std::string("accel p95 ") + g.name + " (m/s^2)",
           [&](const KinematicsPool& p) { return percentile(pooled(p.accel, g.joints), 95); });
      both(std::string("accel p99.9 ") + g.name + " (m/s^2)",
           [&](const KinematicsPool& p) { return percentile(pooled(p.accel, g.joints), 99.9); });
      both(std::string("jerk p95 ") + g.name + " (m/s^3)",
           [&](const KinematicsPool& p) { return percentile(pooled(p.jerk, g.joints), 95); });
    }
    if (has_real) {
      // The real data's per-joint 99.9th percentile of acceleration is the limit for both sets.
      std::vector<double> limit(r.accel.size());
      for (size_t j = 0; j < limit.size(); ++j) limit[j] = percentile(r.accel[j], 99.9);
      row(name, "frames with a joint over real accel p99.9 (share)", share_over(s, limit), share_over(r, limit));
    }
    for (const auto& [label, q] : {std::pair{"p5", 5.0}, std::pair{"p50", 50.0}, std::pair{"p95", 95.0}}) {
      both(std::string("step length ") + label + " (m)", [q = q](const KinematicsPool& p) { return percentile(p.step_lengths, q); });
      both(std::string("cadence ") + label + " (steps/min)", [q = q](const KinematicsPool& p) { return percentile(p.cadences, q); });
      both(std::string("swing ankle peak ") + label + " (m)", [q = q](const KinematicsPool& p) { return percentile(p.clearances, q); });
      both(std::string("knee flexion at strike ") + label + " (deg)",
           [q = q](const KinematicsPool& p) { return percentile(p.strike_knees, q); });
    }
    both("skating: low foot joint speed mean (m/s)", [](const KinematicsPool& p) { return mean_of(p.skate_speeds); });
    both("skating: low foot joint steps > 0.2 m/s (share)",
         [](const KinematicsPool& p) { return share_above(p.skate_speeds, kSkateSpeed); });
    both("frames below the floor (share)", [](const KinematicsPool& p) { return p.frames ? double(p.penetrating_frames) / p.frames : NAN; });
    both("frames floating > 5 cm (share)", [](const KinematicsPool& p) { return p.frames ? double(p.floating_frames) / p.frames : NAN; });
    both("bone length variation max (mm)", [](const KinematicsPool& p) { return 1000 * percentile(p.bone_variations, 100); });
    both("one-frame spike (share of frames)", [](const KinematicsPool& p) {
      return p.spike_candidates ? double(p.spike_frames) / p.spike_candidates : NAN;
    });
  }
  return out;
}

}  // namespace coamd::eval
