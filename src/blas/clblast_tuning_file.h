// The CLBlast tuning file's JSON (format described at read_clblast_tuning_file in
// blas/clblast_tuning.h), apart from the tuner: parsing needs neither CLBlast nor a device, so
// the fuzzer (fuzz/) builds it alone.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "blas/clblast_tuning.h"

namespace coamd {

constexpr const char* kClblastTuningFormat = "coamd-clblast-tuning";
constexpr int kClblastTuningVersion = 1;

// The document of a tuning file's text after its "format" and "version" are checked;
// Status::format_error naming `name` otherwise.
nlohmann::json parse_clblast_tuning_document(const std::string& text, const std::string& name);

// The entries of a tuning file's text; Status::format_error naming `name` and the entry, kernel
// or parameter that is malformed (parameters are non-negative integers).
std::vector<ClblastTuning> parse_clblast_tuning(const std::string& text, const std::string& name);

}  // namespace coamd
