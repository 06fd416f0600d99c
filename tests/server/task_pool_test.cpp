// The decode pool's bounds (server/task_pool.h): tasks and bytes waiting or running.
#include "server/task_pool.h"

#include <gtest/gtest.h>

#include <atomic>
#include <future>

namespace autorig::server {
namespace {

TEST(TaskPool, RefusesBeyondItsTasksAndBytesAndFreesThemWhenDone) {
  std::promise<void> release;
  std::shared_future<void> gate = release.get_future().share();
  std::atomic<int> ran{0};
  {
    TaskPool pool(1, /*max_tasks=*/3, /*max_bytes=*/100);
    auto blocked = [&] {
      gate.wait();
      ++ran;
    };
    EXPECT_TRUE(pool.try_post(blocked, 60));
    EXPECT_FALSE(pool.try_post(blocked, 50)) << "60 + 50 bytes > 100";
    EXPECT_TRUE(pool.try_post(blocked, 40));
    EXPECT_TRUE(pool.try_post(blocked, 0));
    EXPECT_FALSE(pool.try_post(blocked, 0)) << "3 tasks already";
    EXPECT_EQ(pool.load(), std::make_pair(std::int64_t{3}, std::int64_t{100}));
    release.set_value();
    for (int i = 0; i < 1000 && pool.load().first > 0; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    EXPECT_EQ(pool.load(), std::make_pair(std::int64_t{0}, std::int64_t{0}));
    EXPECT_TRUE(pool.try_post([&] { ++ran; }, 500)) << "an idle pool takes one task heavier than max_bytes";
  }
  EXPECT_EQ(ran.load(), 4);
}

}  // namespace
}  // namespace autorig::server
