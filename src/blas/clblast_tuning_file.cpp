#include "blas/clblast_tuning_file.h"

#include "io/atomic_file.h"
#include "runtime/error.h"

namespace coamd {

using nlohmann::json;

json parse_clblast_tuning_document(const std::string& text, const std::string& name) {
  try {
    json doc = json::parse(text);
    if (!doc.is_object() || doc.value("format", std::string()) != kClblastTuningFormat)
      fail(Status::format_error, "'" + name + "' is not a CLBlast tuning file (its \"format\" is not \"" +
                                     kClblastTuningFormat + "\"; `coamd tune-gemm --out` writes one)");
    if (doc.value("version", 0) != kClblastTuningVersion)
      fail(Status::format_error, "'" + name + "': CLBlast tuning version " +
                                     doc.value("version", json()).dump() + " is not " +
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
        for (const auto& [parameter, value] : params.items()) {
          // A float or negative number would not convert to size_t (undefined or wrapped).
          if (!value.is_number_unsigned())
            fail(Status::format_error, where + ", kernel '" + kernel + "': parameter '" + parameter + "' is " +
                                           value.dump() + ", not a non-negative integer");
          out[parameter] = value.get<size_t>();
        }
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
