// WatchJob subscriptions are bounded per job, per peer and in all (server/event_hub.h).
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
  EXPECT_TRUE(hub.subscribe("job-a", "p", subs[0]));
  EXPECT_TRUE(hub.subscribe("job-a", "p", subs[1]));
  EXPECT_FALSE(hub.subscribe("job-a", "p", subs[2])) << "two a job";
  EXPECT_TRUE(hub.subscribe("job-b", "p", subs[2]));
  EXPECT_FALSE(hub.subscribe("job-c", "p", subs[3])) << "three in all";
  EXPECT_EQ(hub.subscribers(), 3u);
  hub.notify("job-a");
  EXPECT_EQ(changes, 2) << "the refused one is not notified";
  hub.unsubscribe("job-a", subs[0]);
  EXPECT_TRUE(hub.subscribe("job-c", "p", subs[3])) << "a slot freed";
  for (const char* job : {"job-a", "job-b", "job-c"})
    for (Counting* s : subs) hub.unsubscribe(job, s);
  EXPECT_EQ(hub.subscribers(), 0u);
  for (Counting* s : subs) s->unref();
}

TEST(EventHub, CapsSubscribersPerPeer) {
  EventHub hub(/*max_per_job=*/10, /*max_total=*/10, /*max_per_peer=*/2);
  int changes = 0;
  std::vector<Counting*> subs;
  for (int i = 0; i < 4; ++i) subs.push_back(new Counting(&changes));
  EXPECT_TRUE(hub.subscribe("job-a", "ipv4:10.0.0.5", subs[0]));
  EXPECT_TRUE(hub.subscribe("job-b", "ipv4:10.0.0.5", subs[1]));
  EXPECT_FALSE(hub.subscribe("job-c", "ipv4:10.0.0.5", subs[2])) << "two a peer, whatever the jobs";
  EXPECT_TRUE(hub.subscribe("job-c", "ipv4:10.0.0.6", subs[2])) << "another peer has its own";
  hub.unsubscribe("job-c", subs[3]);  // never subscribed: frees nothing
  EXPECT_FALSE(hub.subscribe("job-d", "ipv4:10.0.0.5", subs[3]));
  hub.unsubscribe("job-a", subs[0]);
  EXPECT_TRUE(hub.subscribe("job-d", "ipv4:10.0.0.5", subs[3])) << "a slot freed";
  for (const char* job : {"job-a", "job-b", "job-c", "job-d"})
    for (Counting* s : subs) hub.unsubscribe(job, s);
  EXPECT_EQ(hub.subscribers(), 0u);
  for (Counting* s : subs) s->unref();
}

TEST(EventHub, APeerIsItsHostWithoutThePort) {
  EXPECT_EQ(peer_host("ipv4:10.0.0.5:41234"), "ipv4:10.0.0.5");
  EXPECT_EQ(peer_host("ipv6:[::1]:5000"), "ipv6:[::1]");
  EXPECT_EQ(peer_host("ipv6:[::1]"), "ipv6:[::1]");
  EXPECT_EQ(peer_host("unix:/tmp/sock"), "unix:/tmp/sock");
  EXPECT_EQ(peer_host(""), "");
}

}  // namespace
}  // namespace autorig::server
