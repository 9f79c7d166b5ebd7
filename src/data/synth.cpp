#include "data/synth.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <exception>
#include <mutex>
#include <nlohmann/json.hpp>
#include <random>
#include <thread>
#include <vector>

#include "data/captions.h"
#include "data/files.h"
#include "data/humanml3d.h"
#include "io/atomic_file.h"
#include "runtime/error.h"

namespace coamd::data {

std::string synth_clip_id(int index) {
  char id[32];
  std::snprintf(id, sizeof id, "%06d", index);
  return id;
}

uint64_t caption_seed(uint64_t seed, uint64_t index) { return clip_seed(seed, index) ^ 0xC0FFEE5EEDull; }

std::map<std::string, std::vector<std::string>> read_synth_labels(const std::string& path) {
  std::map<std::string, std::vector<std::string>> labels;
  try {
    const auto json = nlohmann::json::parse(io::read_file(path));
    if (!json.is_object()) fail(Status::format_error, path + ": expected an object of id -> label list");
    for (const auto& [id, list] : json.items()) labels[id] = list.get<std::vector<std::string>>();
  } catch (const nlohmann::json::exception& e) {
    fail(Status::format_error, path + ": " + e.what());
  }
  return labels;
}

namespace {

std::string id_list(const std::vector<int>& ids) {
  std::string text;
  for (int i : ids) text += synth_clip_id(i) + "\n";
  return text;
}

}  // namespace

SynthStats write_synth_dataset(const SynthDatasetOptions& options) {
  require(options.clips >= 1, "synth: --clips must be at least 1, got " + std::to_string(options.clips));
  require(!options.out.empty(), "synth: no output directory");
  const auto start = std::chrono::steady_clock::now();
  make_dirs(options.out + "/new_joints");
  make_dirs(options.out + "/texts");

  const int clips = options.clips;
  std::vector<std::vector<std::string>> labels(clips);
  std::vector<int> frames(clips, 0);
  std::atomic<int> next{0};
  std::exception_ptr error;
  std::mutex error_mutex;
  auto work = [&] {
    try {
      for (int i = next++; i < clips; i = next++) {
        const SynthClip clip = synthesize_clip(options.seed, i, options.clip);
        write_humanml3d_clip(options.out, synth_clip_id(i), clip.motion,
                             make_captions(clip.actions, caption_seed(options.seed, i)));
        for (const auto& action : clip.actions)
          for (const auto& label : action_labels(action))
            if (std::find(labels[i].begin(), labels[i].end(), label) == labels[i].end()) labels[i].push_back(label);
        frames[i] = clip.motion.frames;
      }
    } catch (...) {
      std::lock_guard<std::mutex> lock(error_mutex);
      if (!error) error = std::current_exception();
      next = clips;
    }
  };
  // Writing is bound by each file's fsync, not by the CPU: by default several writers per core.
  const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const int threads = std::clamp(options.threads > 0 ? options.threads : std::max(8, 4 * cores), 1, clips);
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(work);
  work();
  for (auto& t : pool) t.join();
  if (error) std::rethrow_exception(error);

  // Splits from a seeded shuffle: train 80 %, val 5 %, test 15 % (rounded down, rest to train).
  std::vector<int> order(clips);
  for (int i = 0; i < clips; ++i) order[i] = i;
  std::mt19937_64 rng(clip_seed(options.seed, ~0ull));
  std::shuffle(order.begin(), order.end(), rng);
  const int n_val = clips * 5 / 100, n_test = clips * 15 / 100;
  std::vector<int> val(order.begin(), order.begin() + n_val);
  std::vector<int> test(order.begin() + n_val, order.begin() + n_val + n_test);
  std::vector<int> train(order.begin() + n_val + n_test, order.end());
  for (auto* split : {&train, &val, &test}) std::sort(split->begin(), split->end());
  io::write_file_atomic(options.out + "/train.txt", id_list(train));
  io::write_file_atomic(options.out + "/val.txt", id_list(val));
  io::write_file_atomic(options.out + "/test.txt", id_list(test));
  std::vector<int> all(clips);
  for (int i = 0; i < clips; ++i) all[i] = i;
  io::write_file_atomic(options.out + "/all.txt", id_list(all));

  nlohmann::ordered_json json = nlohmann::ordered_json::object();
  for (int i = 0; i < clips; ++i) json[synth_clip_id(i)] = labels[i];
  io::write_file_atomic(options.out + "/labels.json", json.dump(1) + "\n");

  SynthStats stats;
  stats.clips = clips;
  for (int f : frames) stats.frames += f;
  stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return stats;
}

}  // namespace coamd::data
