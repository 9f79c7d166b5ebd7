#include "data/normalization.h"

#include <cmath>
#include <nlohmann/json.hpp>

#include "data/npy.h"
#include "io/atomic_file.h"
#include "io/json_fields.h"
#include "runtime/error.h"

namespace coamd::data {
namespace {

bool is_json(const std::string& path) {
  return path.size() >= 5 && path.compare(path.size() - 5, 5, ".json") == 0;
}

void check_stats(const NormStats& stats, const std::string& where) {
  if (stats.mean.empty() || stats.mean.size() != stats.std.size())
    fail(Status::format_error, where + ": mean and std must be non-empty and of one length");
  for (size_t i = 0; i < stats.std.size(); ++i)
    if (!std::isfinite(stats.mean[i]) || !(stats.std[i] > 0.0f) || !std::isfinite(stats.std[i]))
      fail(Status::format_error, where + ": dimension " + std::to_string(i) +
                                     " has a non-finite mean or a std that is not positive");
}

}  // namespace

NormStats compute_stats(const std::vector<const Motion*>& clips, float std_floor) {
  require(!clips.empty(), "compute_stats: no clips");
  require(std_floor > 0.0f, "compute_stats: the std floor must be positive");
  const int dims = clips[0]->joints * 3;
  std::vector<double> sum(dims, 0.0), sum_sq(dims, 0.0);
  // Two passes (mean, then squared deviations) keep the variance accurate in double.
  int64_t frames = 0;
  for (const Motion* clip : clips) {
    require(clip->joints * 3 == dims, "compute_stats: the clips have different joint counts");
    for (int t = 0; t < clip->frames; ++t)
      for (int d = 0; d < dims; ++d) sum[d] += clip->xyz[static_cast<size_t>(t) * dims + d];
    frames += clip->frames;
  }
  require(frames > 0, "compute_stats: the clips have no frames");
  NormStats stats;
  stats.frames = frames;
  stats.std_floor = std_floor;
  std::vector<double> mean(dims);
  for (int d = 0; d < dims; ++d) mean[d] = sum[d] / static_cast<double>(frames);
  for (const Motion* clip : clips)
    for (int t = 0; t < clip->frames; ++t)
      for (int d = 0; d < dims; ++d) {
        const double dev = clip->xyz[static_cast<size_t>(t) * dims + d] - mean[d];
        sum_sq[d] += dev * dev;
      }
  for (int d = 0; d < dims; ++d) {
    stats.mean.push_back(static_cast<float>(mean[d]));
    stats.std.push_back(std::max(static_cast<float>(std::sqrt(sum_sq[d] / frames)), std_floor));
  }
  return stats;
}

NormStats dataset_stats(const Dataset& data, float std_floor) {
  std::vector<const Motion*> clips;
  for (const auto& clip : data.clips) clips.push_back(&clip);
  return compute_stats(clips, std_floor);
}

void normalize(const NormStats& stats, float* x, int64_t rows) {
  const int dims = stats.dims();
  for (int64_t r = 0; r < rows; ++r)
    for (int d = 0; d < dims; ++d) x[r * dims + d] = (x[r * dims + d] - stats.mean[d]) / stats.std[d];
}

void denormalize(const NormStats& stats, float* x, int64_t rows) {
  const int dims = stats.dims();
  for (int64_t r = 0; r < rows; ++r)
    for (int d = 0; d < dims; ++d) x[r * dims + d] = x[r * dims + d] * stats.std[d] + stats.mean[d];
}

std::string stats_to_json(const NormStats& stats, int indent) {
  const nlohmann::json j = {{"dims", stats.dims()},
                            {"frames", stats.frames},
                            {"std_floor", stats.std_floor},
                            {"mean", stats.mean},
                            {"std", stats.std}};
  return j.dump(indent);
}

NormStats stats_from_json(const std::string& text, const std::string& source) {
  NormStats stats;
  try {
    const auto j = nlohmann::json::parse(text);
    stats.mean = io::json_field<std::vector<float>>(j, "mean", source);
    stats.std = io::json_field<std::vector<float>>(j, "std", source);
    stats.frames = io::json_field(j, "frames", int64_t{0}, source);
    stats.std_floor = io::json_field(j, "std_floor", 0.0f, source);
    if (j.contains("dims") && io::json_field<int>(j, "dims", source) != stats.dims())
      fail(Status::format_error, source + ": 'dims' does not match the length of 'mean'");
  } catch (const nlohmann::json::exception& e) {
    fail(Status::format_error, source + " is not a statistics JSON object: " + e.what());
  }
  check_stats(stats, source);
  return stats;
}

void save_stats(const std::string& path, const NormStats& stats) {
  check_stats(stats, "save_stats('" + path + "')");
  if (is_json(path)) {
    io::write_file_atomic(path, stats_to_json(stats, 1) + "\n");
    return;
  }
  std::vector<float> rows(stats.mean);
  rows.insert(rows.end(), stats.std.begin(), stats.std.end());
  write_npy(path, rows.data(), {2, stats.dims()});
}

NormStats load_stats(const std::string& path) {
  if (is_json(path)) return stats_from_json(io::read_file(path), "'" + path + "'");
  const auto a = read_npy<float>(path);
  if (a.shape.size() != 2 || a.shape[0] != 2)
    fail(Status::format_error, "'" + path + "': statistics must have shape (2, dims)");
  NormStats stats;
  stats.mean.assign(a.data.begin(), a.data.begin() + a.shape[1]);
  stats.std.assign(a.data.begin() + a.shape[1], a.data.end());
  check_stats(stats, "'" + path + "'");
  return stats;
}

}  // namespace coamd::data
