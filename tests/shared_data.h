// Tests that read ../shared/data (AUTORIG_SHARED_DATA_DIR) skip when it is missing, except
// under CI (the CI environment variable set), which has the data: there a missing file fails
// the test, so a green CI cannot mean that none of them ran.
#pragma once

#include <gtest/gtest.h>

#include <cstdlib>

namespace autorig::testing {

inline bool data_required() { return std::getenv("CI") != nullptr; }

}  // namespace autorig::testing

// In a TEST body, like GTEST_SKIP(): `if (!present) AUTORIG_SKIP_WITHOUT_DATA() << "what";`
// (the same statement gtest's GTEST_SKIP and GTEST_FAIL expand to, with the kind chosen here).
#define AUTORIG_SKIP_WITHOUT_DATA()                                                               \
  return ::testing::internal::AssertHelper(::autorig::testing::data_required()                    \
                                               ? ::testing::TestPartResult::kFatalFailure         \
                                               : ::testing::TestPartResult::kSkip,                \
                                           __FILE__, __LINE__,                                    \
                                           ::autorig::testing::data_required()                    \
                                               ? "CI is set, so the shared data must be there"    \
                                               : "") = ::testing::Message()
