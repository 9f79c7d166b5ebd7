// The CLBlast tuning file parser on malformed values (fuzz_clblast_tuning's target): a float, a
// negative or a boolean parameter converted to size_t (undefined for large floats) before.
#include <gtest/gtest.h>

#include "blas/clblast_tuning_file.h"
#include "runtime/error.h"

namespace coamd {
namespace {

std::string tuning_with(const std::string& params) {
  return R"({"format": "coamd-clblast-tuning", "version": 1, "entries": [{"device": "d", "driver": "1",
             "kernels": {"XgemmDirect": )" + params + "}}]}";
}

TEST(ClblastTuningFile, ParametersMustBeNonNegativeIntegers) {
  const auto entries = parse_clblast_tuning(tuning_with(R"({"WGD": 64, "PADA": 0})"), "t.json");
  ASSERT_EQ(entries.size(), 1u);
  EXPECT_EQ(entries[0].kernels.at("XgemmDirect").at("WGD"), 64u);
  for (const char* bad : {"1e300", "-1", "2.5", "true", "\"8\"", "null"}) {
    SCOPED_TRACE(bad);
    try {
      parse_clblast_tuning(tuning_with(std::string(R"({"WGD": )") + bad + "}"), "t.json");
      ADD_FAILURE() << "accepted";
    } catch (const Error& e) {
      EXPECT_EQ(e.status(), Status::format_error);
      EXPECT_NE(std::string(e.what()).find("'t.json'"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("kernel 'XgemmDirect': \"WGD\" is"), std::string::npos) << e.what();
    }
  }
  for (const char* doc : {R"({"format": "coamd-clblast-tuning", "version": 1, "entries": {"a": 1}})",
                          R"({"format": "coamd-clblast-tuning", "version": 1, "entries": [7]})",
                          R"({"format": "coamd-clblast-tuning", "version": 1, "entries": [{"device": "d",
                               "driver": "1", "kernels": {"Xgemm": [1, 2]}}]})"}) {
    SCOPED_TRACE(doc);
    EXPECT_THROW(parse_clblast_tuning(doc, "t.json"), Error);
  }
}

// fuzz_clblast_tuning found a version of 2.2e203 converted to int.
TEST(ClblastTuningFile, VersionMustBeTheIntegerOne) {
  for (const char* version : {"2.22222e+203", "1.0", "-1e300", "\"1\"", "2", "null"}) {
    SCOPED_TRACE(version);
    const std::string doc =
        std::string(R"({"format": "coamd-clblast-tuning", "entries": [], "version": )") + version + "}";
    try {
      parse_clblast_tuning(doc, "t.json");
      ADD_FAILURE() << "accepted";
    } catch (const Error& e) {
      EXPECT_EQ(e.status(), Status::format_error);
      EXPECT_NE(std::string(e.what()).find("'t.json': CLBlast tuning"), std::string::npos) << e.what();
    }
  }
  EXPECT_TRUE(parse_clblast_tuning(R"({"format": "coamd-clblast-tuning", "version": 1, "entries": []})", "t.json")
                  .empty());
}

}  // namespace
}  // namespace coamd
