// Typed JSON fields (io/json_fields.h) at the edges of each type's range, and every config reader
// that uses them on the value that was undefined behaviour before (fuzz_clblast_tuning found
// 2.2e203 converted to int).
#include <gtest/gtest.h>

#include <cstdint>
#include <functional>
#include <string>

#include "io/json_fields.h"
#include "models/autoencoder.h"
#include "models/evaluator.h"
#include "models/generator.h"
#include "models/length_predictor.h"
#include "models/recognizer.h"

namespace coamd {
namespace {

using nlohmann::json;

// The field "x" of {"x": <text>} as T, or the error's message.
template <class T>
std::string refusal(const std::string& text) {
  try {
    io::json_field<T>(json::parse("{\"x\": " + text + "}"), "x", "doc");
    return "";
  } catch (const Error& e) {
    EXPECT_EQ(e.status(), Status::format_error);
    return e.what();
  }
}

TEST(JsonField, IntegersConvertOnlyInsideTheirRange) {
  const json j = json::parse(R"({"a": 2147483647, "b": -2147483648, "c": 0, "d": 18446744073709551615})");
  EXPECT_EQ(io::json_field<int>(j, "a", "doc"), 2147483647);
  EXPECT_EQ(io::json_field<int>(j, "b", "doc"), -2147483647 - 1);
  EXPECT_EQ(io::json_field<size_t>(j, "c", "doc"), 0u);
  EXPECT_EQ(io::json_field<uint64_t>(j, "d", "doc"), UINT64_MAX);
  for (const char* bad : {"2147483648", "-2147483649", "2.0", "2.2e203", "-1e300", "true", "\"7\"", "null", "[1]"}) {
    SCOPED_TRACE(bad);
    const std::string message = refusal<int>(bad);
    EXPECT_NE(message.find("doc: \"x\" is "), std::string::npos) << message;
    EXPECT_NE(message.find("an integer in [-2147483648, 2147483647]"), std::string::npos) << message;
  }
  EXPECT_NE(refusal<size_t>("-1"), "");
  EXPECT_NE(refusal<uint64_t>("18446744073709551616"), "");  // parsed as a float
  EXPECT_NE(refusal<int64_t>("9223372036854775808"), "");    // parsed as unsigned
  EXPECT_EQ(refusal<int64_t>("-9223372036854775808"), "");
}

TEST(JsonField, FloatsMustBeNumbersInTheirRange) {
  EXPECT_EQ(refusal<float>("3.4e38"), "");
  EXPECT_EQ(refusal<float>("-7"), "");
  EXPECT_EQ(refusal<double>("1e300"), "");
  for (const char* bad : {"3.5e38", "-1e39", "1e300", "\"0.1\"", "false", "null"}) {
    SCOPED_TRACE(bad);
    EXPECT_NE(refusal<float>(bad).find("a finite number in the range of float"), std::string::npos);
  }
}

TEST(JsonField, StringsBooleansAndArraysCheckEveryElement) {
  EXPECT_EQ(refusal<std::string>("\"s\""), "");
  EXPECT_NE(refusal<std::string>("1"), "");
  EXPECT_EQ(refusal<bool>("true"), "");
  EXPECT_NE(refusal<bool>("1"), "");
  EXPECT_EQ(refusal<std::vector<int>>("[1, -2, 3]"), "");
  EXPECT_NE(refusal<std::vector<int>>("[1, 2.5e203]").find("an array of an integer"), std::string::npos);
  EXPECT_NE(refusal<std::vector<float>>("[0.5, 1e39]"), "");
  EXPECT_NE(refusal<std::vector<std::string>>("[\"a\", 1]"), "");
  EXPECT_NE(refusal<std::vector<int>>("{\"a\": 1}"), "");
}

TEST(JsonField, AnAbsentKeyTakesTheFallbackAndAPresentOneIsChecked) {
  const json j = json::parse(R"({"width": 8, "bad": 1.5})");
  EXPECT_EQ(io::json_field(j, "width", 3, "doc"), 8);
  EXPECT_EQ(io::json_field(j, "depth", 3, "doc"), 3);
  EXPECT_THROW(io::json_field(j, "bad", 3, "doc"), Error);
  try {
    io::json_field<int>(j, "depth", "doc");
    ADD_FAILURE() << "a missing required key was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("\"depth\" is missing"), std::string::npos) << e.what();
  }
  const std::string long_array = "[" + std::string(200, '1') + ".5]";
  EXPECT_LT(refusal<int>(long_array).size(), 200u);  // a huge value is shown cut short
}

// Each model config read from a checkpoint refuses a width of 2.2e203, naming its config and key.
TEST(JsonField, EveryConfigReaderRefusesAnOutOfRangeNumber) {
  const std::vector<std::pair<std::string, std::function<void(const std::string&)>>> readers = {
      {"autoencoder config", [](const std::string& t) { models::AeConfig::from_json(t); }},
      {"recognizer config", [](const std::string& t) { models::MarConfig::from_json(t); }},
      {"length predictor config", [](const std::string& t) { models::LengthPredictorConfig::from_json(t); }},
      {"evaluator config", [](const std::string& t) { models::EvaluatorConfig::from_json(t); }},
  };
  const std::vector<std::string> keys = {"width", "width", "input", "embedding"};
  for (size_t i = 0; i < readers.size(); ++i) {
    SCOPED_TRACE(readers[i].first);
    readers[i].second("{}");  // every key absent: the defaults
    try {
      readers[i].second("{\"" + keys[i] + "\": 2.2e203}");
      ADD_FAILURE() << "accepted";
    } catch (const Error& e) {
      EXPECT_EQ(e.status(), Status::format_error);
      EXPECT_NE(std::string(e.what()).find(readers[i].first + ": \"" + keys[i] + "\""), std::string::npos)
          << e.what();
    }
  }
  EXPECT_THROW(models::GeneratorConfig::from_json(R"({"transformer": {"heads": -1e300}})"), Error);
  EXPECT_THROW(models::GeneratorConfig::from_json(R"({"head": {"eps": 1e39}})"), Error);
  EXPECT_THROW(models::GeneratorConfig::from_json(R"({"multiplier": 4.5})"), Error);
}

}  // namespace
}  // namespace coamd
