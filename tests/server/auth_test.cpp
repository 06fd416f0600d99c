#include "server/auth.h"

#include <gtest/gtest.h>

namespace autorig::server {
namespace {

TEST(TokenSetTest, ReadsOneTokenPerLineSkippingCommentsAndBlanks) {
  auto set = TokenSet::from_text("# studio tokens\n\n  alpha-123  \nbeta\n#gamma\n");
  ASSERT_TRUE(set.ok());
  EXPECT_EQ(set->size(), 2u);
  EXPECT_TRUE(set->allows("alpha-123"));
  EXPECT_TRUE(set->allows("beta"));
  EXPECT_FALSE(set->allows("gamma"));
  EXPECT_FALSE(set->allows("alpha"));
  EXPECT_FALSE(set->allows(""));
}

TEST(TokenSetTest, ChecksTheBearerHeader) {
  auto set = TokenSet::from_text("s3cret\n");
  ASSERT_TRUE(set.ok());
  EXPECT_TRUE(set->check_header("Bearer s3cret").ok());
  EXPECT_TRUE(set->check_header("bearer s3cret").ok());
  EXPECT_EQ(set->check_header("").code(), absl::StatusCode::kUnauthenticated);
  EXPECT_EQ(set->check_header("Bearer wrong").code(), absl::StatusCode::kUnauthenticated);
  EXPECT_EQ(set->check_header("Basic s3cret").code(), absl::StatusCode::kUnauthenticated);
  EXPECT_EQ(set->check_header("s3cret").code(), absl::StatusCode::kUnauthenticated);
  EXPECT_EQ(set->check_header("Bearer ").code(), absl::StatusCode::kUnauthenticated);
}

TEST(TokenSetTest, WithoutTokensEverythingIsAllowed) {
  TokenSet none;
  EXPECT_FALSE(none.enabled());
  EXPECT_TRUE(none.check_header("").ok());
}

TEST(TokenSetTest, AFileWithoutTokensOrAMissingFileIsAnError) {
  EXPECT_EQ(TokenSet::load("/nonexistent/tokens").status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(TokenSet::from_text("two words\n").status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace autorig::server
