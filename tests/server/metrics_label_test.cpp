// The method label of the call metrics is bounded: a client's made-up method is "other".
#include "server/metrics_interceptor.h"

#include <gtest/gtest.h>

namespace autorig::server {
namespace {

TEST(MethodLabel, OursAndGrpcsByNameAnythingElseOther) {
  EXPECT_EQ(method_label("/autorig.v1.RigService/Predict"), "autorig.v1.RigService/Predict");
  EXPECT_EQ(method_label("/autorig.v1.WorkerService/PullWork"), "autorig.v1.WorkerService/PullWork");
  EXPECT_EQ(method_label("/grpc.health.v1.Health/Check"), "grpc.health.v1.Health/Check");
  EXPECT_EQ(method_label("/autorig.v1.RigService/Predict9f3a"), "other");
  EXPECT_EQ(method_label("/autorig.v1.NoSuchService/Predict"), "other");
  EXPECT_EQ(method_label("/x" + std::string(1000, 'y')), "other");
  EXPECT_EQ(method_label(""), "other");
}

}  // namespace
}  // namespace autorig::server
