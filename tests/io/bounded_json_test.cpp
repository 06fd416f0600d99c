// JSON from outside the process, within limits (core/io/bounded_json.h).
#include "core/io/bounded_json.h"

#include <gtest/gtest.h>

#include <string>

namespace autorig::io {
namespace {

std::string nested(int depth) { return std::string(static_cast<std::size_t>(depth), '[') + std::string(static_cast<std::size_t>(depth), ']'); }

TEST(BoundedJson, ParsesWithinTheLimits) {
  auto j = parse_bounded_json(R"({"a": [1, {"b": "[[[[["}]})", "t.json", {.max_depth = 3, .max_bytes = 100});
  ASSERT_TRUE(j.ok()) << j.status();
  EXPECT_EQ((*j)["a"][1]["b"], "[[[[[") << "brackets inside strings do not nest";
  EXPECT_TRUE(parse_bounded_json(nested(32), "t.json").ok());
}

TEST(BoundedJson, RefusesDeepLargeAndBrokenText) {
  const auto deep = parse_bounded_json(nested(100'000), "deep.json");
  ASSERT_EQ(deep.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(deep.status().message(), "deep.json: JSON nests deeper than 32 levels at byte 32");
  const auto escaped = parse_bounded_json(R"(["\"[[", [[]]])", "e.json", {.max_depth = 2});
  EXPECT_NE(escaped.status().message().find("deeper than 2 levels"), std::string::npos) << "an escaped quote ends no string";
  const auto big = parse_bounded_json(std::string(101, ' '), "big.json", {.max_bytes = 100});
  EXPECT_EQ(big.status().message(), "big.json: 101 bytes of JSON, more than the limit of 100");
  const auto broken = parse_bounded_json("{\"a\": ", "broken.json");
  ASSERT_EQ(broken.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(broken.status().message().find("broken.json: not JSON"), std::string::npos) << broken.status();
}

}  // namespace
}  // namespace autorig::io
