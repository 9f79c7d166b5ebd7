#include <gtest/gtest.h>

#include <string>

#include "coamd/coamd.h"
#include "coamd/coamd.hpp"

namespace {

TEST(CApi, ListsDevicesAndDescribesThem) {
  int count = 0;
  ASSERT_EQ(coamd_device_count(&count), COAMD_OK) << coamd_last_error();
  ASSERT_GT(count, 0);
  size_t needed = 0;
  ASSERT_EQ(coamd_device_describe(0, nullptr, 0, &needed), COAMD_OK);
  std::string text(needed, '\0');
  ASSERT_EQ(coamd_device_describe(0, text.data(), text.size(), nullptr), COAMD_OK);
  EXPECT_NE(text.find("[0]"), std::string::npos);
  char small[8];
  ASSERT_EQ(coamd_device_describe(0, small, sizeof small, nullptr), COAMD_OK);
  EXPECT_EQ(std::string(small).size(), 7u);  // truncated, NUL-terminated
}

TEST(CApi, ErrorsAreStatusesWithMessages) {
  EXPECT_EQ(coamd_device_count(nullptr), COAMD_INVALID_ARGUMENT);
  EXPECT_NE(std::string(coamd_last_error()).find("count"), std::string::npos);
  EXPECT_EQ(coamd_device_describe(9999, nullptr, 0, nullptr), COAMD_DEVICE_NOT_FOUND);
  coamd_context* ctx = reinterpret_cast<coamd_context*>(0x1);
  EXPECT_EQ(coamd_context_init("no-such-device-xyz", &ctx), COAMD_DEVICE_NOT_FOUND);
  EXPECT_EQ(ctx, nullptr);
  EXPECT_NE(std::string(coamd_last_error()).find("no-such-device-xyz"), std::string::npos);
  EXPECT_STREQ(coamd_status_name(COAMD_BUILD_ERROR), "kernel build error");
}

TEST(CApi, ContextRunsTheSelftest) {
  coamd_cpp::ContextPtr ctx;
  {
    coamd_context* raw = nullptr;
    ASSERT_EQ(coamd_context_init(nullptr, &raw), COAMD_OK) << coamd_last_error();
    ctx.reset(raw);
  }
  char name[256];
  ASSERT_EQ(coamd_context_device_name(ctx.get(), name, sizeof name, nullptr), COAMD_OK);
  EXPECT_GT(std::string(name).size(), 0u);
  int passed = 0;
  ASSERT_EQ(coamd_context_selftest(ctx.get(), &passed), COAMD_OK) << coamd_last_error();
  EXPECT_EQ(passed, 1);
  EXPECT_STREQ(coamd_last_error(), "");
}

}  // namespace
