// Error-path checks shared by the op tests: a call must throw coamd::Error with
// Status::invalid_argument and name the offending tensor in quotes.
#pragma once

#include <gtest/gtest.h>

#include <functional>
#include <string>

#include "runtime/error.h"

namespace coamd::test {

inline void expect_error_naming(const std::function<void()>& call, const std::string& tensor) {
  try {
    call();
    ADD_FAILURE() << "expected an error naming '" << tensor << "'";
  } catch (const Error& e) {
    EXPECT_EQ(e.status(), Status::invalid_argument) << e.what();
    EXPECT_NE(std::string(e.what()).find("'" + tensor + "'"), std::string::npos) << e.what();
  }
}

}  // namespace coamd::test
