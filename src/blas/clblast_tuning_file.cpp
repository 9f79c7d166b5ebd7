#include "blas/clblast_tuning_file.h"

#include "io/atomic_file.h"
#include "io/json_fields.h"
#include "runtime/error.h"

namespace coamd {

using nlohmann::json;

json parse_clblast_tuning_document(const std::string& text, const std::string& name) {
  try {
    json doc = json::parse(text);
    if (!doc.is_object() || doc.value("format", std::string()) != kClblastTuningFormat)
      fail(Status::format_error, "'" + name + "' is not a CLBlast tuning file (its \"format\" is not \"" +
                                     kClblastTuningFormat + "\"; `coamd tune-gemm --out` writes one)");
    const std::string what = "'" + name + "': CLBlast tuning";
    const int version = io::json_field<int>(doc, "version", what);
    if (version != kClblastTuningVersion)
      fail(Status::format_error, what + " version " + std::to_string(version) + " is not " +
                                     std::to_string(kClblastTuningVersion));
    return doc;
  } catch (const json::exception& e) {
    fail(Status::format_error, "'" + name + "': CLBlast tuning: " + e.what());
  }
}

std::vector<ClblastTuning> parse_clblast_tuning(const std::string& text, const std::string& name) {
  const json doc = parse_clblast_tuning_document(text, name);
  std::vector<ClblastTuning> entries;
  try {
    const json& list = doc.at("entries");
    if (!list.is_array()) fail(Status::format_error, "'" + name + "': CLBlast tuning: \"entries\" is not an array");
    for (const json& e : list) {
      const std::string where = "'" + name + "': CLBlast tuning entry " + std::to_string(entries.size());
      if (!e.is_object()) fail(Status::format_error, where + " is not an object");
      ClblastTuning t;
      t.device = e.at("device").get<std::string>();
      t.driver = e.at("driver").get<std::string>();
      const json& kernels = e.at("kernels");
      if (!kernels.is_object()) fail(Status::format_error, where + ": \"kernels\" is not an object");
      for (const auto& [kernel, params] : kernels.items()) {
        if (!params.is_object())
          fail(Status::format_error, where + ", kernel '" + kernel + "': parameters are not an object");
        ClblastParameters& out = t.kernels[kernel];
        for (const auto& parameter : params.items())
          out[parameter.key()] = io::json_field<size_t>(params, parameter.key(), where + ", kernel '" + kernel + "'");
      }
      entries.push_back(t);
    }
  } catch (const json::exception& e) {
    fail(Status::format_error, "'" + name + "': CLBlast tuning: " + e.what());
  }
  return entries;
}

std::vector<ClblastTuning> read_clblast_tuning_file(const std::string& path) {
  return parse_clblast_tuning(io::read_file(path), path);
}

}  // namespace coamd
