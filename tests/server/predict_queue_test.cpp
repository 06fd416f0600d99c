#include "server/predict_queue.h"

#include <gtest/gtest.h>

namespace autorig::server {
namespace {

using std::chrono::milliseconds;

class PredictQueueTest : public ::testing::Test {
 protected:
  PendingPtr make(const std::string& id, milliseconds timeout = milliseconds(1000)) {
    auto p = std::make_shared<PendingPredict>();
    p->item.set_request_id(id);
    p->enqueued = clock_.now();
    p->deadline = clock_.now() + timeout;
    return p;
  }
  static std::vector<std::string> ids(const std::vector<PendingPtr>& batch) {
    std::vector<std::string> out;
    for (const auto& p : batch) out.push_back(p->item.request_id());
    return out;
  }
  ManualClock clock_;
};

TEST_F(PredictQueueTest, ABatchIsReadyAtMaxBatchSizeAtOnce) {
  PredictQueue queue(16, 3, milliseconds(50));
  ASSERT_TRUE(queue.push(make("a")).ok());
  ASSERT_TRUE(queue.push(make("b")).ok());
  EXPECT_FALSE(queue.ready(clock_.now()));
  ASSERT_TRUE(queue.push(make("c")).ok());
  ASSERT_TRUE(queue.push(make("d")).ok());
  EXPECT_TRUE(queue.ready(clock_.now()));
  EXPECT_EQ(ids(queue.take_batch()), (std::vector<std::string>{"a", "b", "c"}));
  EXPECT_EQ(queue.size(), 1u);
  EXPECT_FALSE(queue.ready(clock_.now()));
}

TEST_F(PredictQueueTest, APartialBatchIsReadyAfterTheDelayOfItsOldest) {
  PredictQueue queue(16, 8, milliseconds(50));
  ASSERT_TRUE(queue.push(make("a")).ok());
  clock_.advance(milliseconds(30));
  ASSERT_TRUE(queue.push(make("b")).ok());
  EXPECT_FALSE(queue.ready(clock_.now()));
  EXPECT_EQ(*queue.next_event(), clock_.now() + milliseconds(20));
  clock_.advance(milliseconds(19));
  EXPECT_FALSE(queue.ready(clock_.now()));
  clock_.advance(milliseconds(1));
  EXPECT_TRUE(queue.ready(clock_.now()));
  EXPECT_EQ(ids(queue.take_batch()), (std::vector<std::string>{"a", "b"}));
  EXPECT_TRUE(queue.empty());
  EXPECT_FALSE(queue.next_event().has_value());
}

TEST_F(PredictQueueTest, AFullQueueRefusesWithResourceExhausted) {
  PredictQueue queue(2, 8, milliseconds(50));
  ASSERT_TRUE(queue.push(make("a")).ok());
  ASSERT_TRUE(queue.push(make("b")).ok());
  const absl::Status full = queue.push(make("c"));
  EXPECT_EQ(full.code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(full.message().find("queue_depth"), std::string::npos);
  EXPECT_EQ(queue.size(), 2u);
  queue.take_batch();
  EXPECT_TRUE(queue.push(make("c")).ok());
}

TEST_F(PredictQueueTest, ARequestPastItsDeadlineIsTakenOutAndNeverBatched) {
  PredictQueue queue(16, 8, milliseconds(50));
  ASSERT_TRUE(queue.push(make("short", milliseconds(10))).ok());
  ASSERT_TRUE(queue.push(make("long", milliseconds(500))).ok());
  EXPECT_EQ(*queue.next_event(), clock_.now() + milliseconds(10));  // the deadline comes first
  clock_.advance(milliseconds(10));
  auto expired = queue.expire(clock_.now());
  EXPECT_EQ(ids(expired), (std::vector<std::string>{"short"}));
  clock_.advance(milliseconds(40));
  ASSERT_TRUE(queue.ready(clock_.now()));
  EXPECT_EQ(ids(queue.take_batch()), (std::vector<std::string>{"long"}));
}

TEST_F(PredictQueueTest, AnsweredRequestsAreDroppedAndRequeuedOnesGoFirst) {
  PredictQueue queue(16, 8, milliseconds(0));
  auto a = make("a");
  ASSERT_TRUE(queue.push(a).ok());
  ASSERT_TRUE(queue.push(make("b")).ok());
  a->complete(grpc::Status::CANCELLED);  // the client went away
  EXPECT_TRUE(queue.expire(clock_.now()).empty());
  EXPECT_EQ(queue.size(), 1u);
  queue.push_front({make("x"), make("y")});
  EXPECT_EQ(ids(queue.take_batch()), (std::vector<std::string>{"x", "y", "b"}));
}

TEST_F(PredictQueueTest, ABatchStaysWithinTheMessageSizeButTakesAtLeastOne) {
  PredictQueue queue(16, 8, milliseconds(0));
  for (const char* id : {"a", "b", "c"}) {
    auto p = make(id);
    p->item.mutable_mesh()->mutable_vertices()->Resize(3000, 1.f);  // ~12 KB each
    ASSERT_TRUE(queue.push(p).ok());
  }
  EXPECT_EQ(ids(queue.take_batch(25'000)), (std::vector<std::string>{"a", "b"}));
  EXPECT_EQ(ids(queue.take_batch(100)), (std::vector<std::string>{"c"}));  // alone, even if larger
}

// A file whose scene comes back weighs what the answer will: two 3 MB originals do not share
// a 64 MB batch, though their requests would fit.
TEST_F(PredictQueueTest, AReturnedSceneCountsAtTheSizeOfTheAnswer) {
  PredictQueue queue(16, 8, milliseconds(50));
  for (const char* id : {"a", "b"}) {
    auto p = make(id);
    p->item.mutable_source_file()->set_data(std::string(3 << 20, 'x'));
    EXPECT_GE(PredictQueue::batch_bytes(p->item), PredictQueue::kSceneGrowth * (3u << 20));
    ASSERT_TRUE(queue.push(p).ok());
  }
  EXPECT_EQ(ids(queue.take_batch(64u << 20)), (std::vector<std::string>{"a"}));
  EXPECT_EQ(ids(queue.take_batch(64u << 20)), (std::vector<std::string>{"b"}));
}

TEST_F(PredictQueueTest, CompleteAnswersOnce) {
  auto p = make("a");
  int replies = 0;
  grpc::StatusCode code{};
  p->reply = [&](const grpc::Status& s, autorig::v1::PredictResponse&&) {
    ++replies;
    code = s.error_code();
  };
  EXPECT_TRUE(p->complete(grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED, "late")));
  EXPECT_FALSE(p->complete(grpc::Status::OK));
  EXPECT_EQ(replies, 1);
  EXPECT_EQ(code, grpc::StatusCode::DEADLINE_EXCEEDED);
}

}  // namespace
}  // namespace autorig::server
