// WatchJob subscriptions are bounded per job and in all (server/event_hub.h).
#include "server/event_hub.h"

#include <gtest/gtest.h>

#include <vector>

namespace autorig::server {
namespace {

class Counting final : public JobSubscriber {
 public:
  explicit Counting(int* changes) : changes_(changes) {}
  void on_job_changed() override { ++*changes_; }
  void on_shutdown() override {}

 private:
  int* changes_;
};

TEST(EventHub, CapsSubscribersPerJobAndInAll) {
  EventHub hub(/*max_per_job=*/2, /*max_total=*/3);
  int changes = 0;
  std::vector<Counting*> subs;
  for (int i = 0; i < 5; ++i) subs.push_back(new Counting(&changes));
  EXPECT_TRUE(hub.subscribe("job-a", subs[0]));
  EXPECT_TRUE(hub.subscribe("job-a", subs[1]));
  EXPECT_FALSE(hub.subscribe("job-a", subs[2])) << "two a job";
  EXPECT_TRUE(hub.subscribe("job-b", subs[2]));
  EXPECT_FALSE(hub.subscribe("job-c", subs[3])) << "three in all";
  EXPECT_EQ(hub.subscribers(), 3u);
  hub.notify("job-a");
  EXPECT_EQ(changes, 2) << "the refused one is not notified";
  hub.unsubscribe("job-a", subs[0]);
  EXPECT_TRUE(hub.subscribe("job-c", subs[3])) << "a slot freed";
  for (const char* job : {"job-a", "job-b", "job-c"})
    for (Counting* s : subs) hub.unsubscribe(job, s);
  EXPECT_EQ(hub.subscribers(), 0u);
  for (Counting* s : subs) s->unref();
}

}  // namespace
}  // namespace autorig::server
