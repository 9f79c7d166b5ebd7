// A call must throw coamd::Error with `status` and a message containing every one of `words`
// (the file, the tensor, what was expected).
#pragma once

#include <gtest/gtest.h>

#include <functional>
#include <string>
#include <vector>

#include "runtime/error.h"

namespace coamd::test {

inline void expect_error(const std::function<void()>& call, Status status, const std::vector<std::string>& words) {
  try {
    call();
    ADD_FAILURE() << "expected an error";
  } catch (const Error& e) {
    EXPECT_EQ(e.status(), status) << e.what();
    for (const std::string& w : words) EXPECT_NE(std::string(e.what()).find(w), std::string::npos) << e.what();
  }
}

}  // namespace coamd::test
