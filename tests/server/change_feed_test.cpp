// ChangeFeed (server/change_feed.h): handlers run on the feed's thread, not the poster's;
// repeats of a pending id coalesce; flush() waits for what was posted; stop() drains.
#include "server/change_feed.h"

#include <gtest/gtest.h>

#include <atomic>
#include <map>
#include <mutex>
#include <thread>

namespace autorig::server {
namespace {

TEST(ChangeFeed, HandlesOffThePostingThreadAndCoalescesPendingRepeats) {
  std::mutex mu;
  std::map<std::string, int> handled;
  std::atomic<bool> on_poster{false};
  std::atomic<bool> release{false};
  const auto poster = std::this_thread::get_id();
  ChangeFeed feed([&](const std::string& id) {
    if (std::this_thread::get_id() == poster) on_poster = true;
    while (id == "block" && !release.load()) std::this_thread::yield();
    std::lock_guard lock(mu);
    ++handled[id];
  });
  feed.post("block");  // holds the thread while the posts below queue up
  for (int i = 0; i < 100; ++i) feed.post("job-a");
  feed.post("job-b");
  release = true;
  feed.flush();
  EXPECT_FALSE(on_poster.load());
  std::lock_guard lock(mu);
  EXPECT_EQ(handled["job-a"], 1) << "100 pending posts of one id are one change";
  EXPECT_EQ(handled["job-b"], 1);
}

TEST(ChangeFeed, StopHandlesWhatIsPendingAndDropsLaterPosts) {
  std::atomic<int> handled{0};
  ChangeFeed feed([&](const std::string&) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    ++handled;
  });
  for (int i = 0; i < 5; ++i) feed.post("job-" + std::to_string(i));
  feed.stop();
  EXPECT_EQ(handled.load(), 5);
  feed.post("late");
  feed.flush();  // returns: the thread has ended
  EXPECT_EQ(handled.load(), 5);
}

}  // namespace
}  // namespace autorig::server
