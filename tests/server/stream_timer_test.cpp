// StreamTimer (server/stream_timer.h): expiry after the idle timeout, touch() postponing it,
// remove() cancelling it and waiting out a running expire().
#include "server/stream_timer.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <thread>

namespace autorig::server {
namespace {

using namespace std::chrono_literals;

bool wait_for(const std::atomic<int>& value, int expected, std::chrono::milliseconds limit) {
  const auto end = std::chrono::steady_clock::now() + limit;
  while (value.load() != expected && std::chrono::steady_clock::now() < end) std::this_thread::sleep_for(1ms);
  return value.load() == expected;
}

TEST(StreamTimer, ExpiresOnceAfterTheTimeout) {
  StreamTimer timer;
  std::atomic<int> fired{0};
  timer.add(20ms, [&] { ++fired; });
  EXPECT_TRUE(wait_for(fired, 1, 2000ms));
  std::this_thread::sleep_for(50ms);
  EXPECT_EQ(fired.load(), 1);
  EXPECT_EQ(timer.size(), 0u);
}

TEST(StreamTimer, TouchPostponesAndRemoveCancels) {
  StreamTimer timer;
  std::atomic<int> fired{0};
  const StreamTimer::Id id = timer.add(150ms, [&] { ++fired; });
  for (int i = 0; i < 6; ++i) {  // 300 ms of touches, each within the timeout
    std::this_thread::sleep_for(50ms);
    timer.touch(id);
  }
  EXPECT_EQ(fired.load(), 0);
  timer.remove(id);
  std::this_thread::sleep_for(250ms);
  EXPECT_EQ(fired.load(), 0);
  timer.remove(0);  // "none": ignored, returns at once
}

TEST(StreamTimer, RemoveWaitsForARunningExpireAndMayBeCalledFromIt) {
  StreamTimer timer;
  std::atomic<int> state{0};  // 1 while expire runs, 2 after
  const StreamTimer::Id id = timer.add(1ms, [&] {
    state = 1;
    std::this_thread::sleep_for(100ms);
    state = 2;
  });
  ASSERT_TRUE(wait_for(state, 1, 2000ms));
  timer.remove(id);
  EXPECT_EQ(state.load(), 2);  // remove() returned only after expire() ended

  std::atomic<int> done{0};
  StreamTimer::Id self = 0;
  std::atomic<bool> added{false};
  self = timer.add(1ms, [&] {
    while (!added.load()) std::this_thread::yield();
    timer.remove(self);  // the stream's own cleanup, inside its expire: must not deadlock
    ++done;
  });
  added = true;
  EXPECT_TRUE(wait_for(done, 1, 2000ms));
}

}  // namespace
}  // namespace autorig::server
