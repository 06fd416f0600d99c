// Idle deadlines for streams, which the gRPC callback API does not time: a stream added
// with a timeout has its `expire` called once, on this timer's thread, when the timeout
// passes with no touch().  UploadDataset / UploadJobArtifact use it to cancel an upload
// whose client went silent (upload_idle_timeout_ms).
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <thread>

namespace autorig::server {

class StreamTimer {
 public:
  using Id = std::uint64_t;
  using Duration = std::chrono::steady_clock::duration;

  StreamTimer();
  ~StreamTimer();  // stop()
  StreamTimer(const StreamTimer&) = delete;
  StreamTimer& operator=(const StreamTimer&) = delete;

  // Ids start at 1; 0 is "none" (touch and remove ignore it).
  Id add(Duration timeout, std::function<void()> expire);
  // The stream is alive: its deadline moves to now + its timeout.
  void touch(Id id);
  // After it returns, the stream's expire() is neither running nor due (unless remove()
  // is called from inside that expire(), which then simply ends).
  void remove(Id id);
  std::size_t size() const;
  void stop();

 private:
  struct Entry {
    std::chrono::steady_clock::time_point deadline;
    Duration timeout;
    std::function<void()> expire;
  };
  void run();

  mutable std::mutex mu_;
  std::condition_variable changed_;
  std::map<Id, Entry> entries_;
  Id next_id_ = 1;
  Id firing_ = 0;  // the id whose expire() runs now, outside the lock
  bool stopping_ = false;
  std::thread thread_;
};

}  // namespace autorig::server
