// The store's change notifications, taken off the thread that committed them: post()
// records a job id (a repeat of a pending id coalesces with it) and returns at once; one
// thread runs the handler for each id, in the order first posted.  Without it the WatchJob
// fan-out (two SQLite reads per stream), the job metrics and the dispatcher's wake-up ran on
// every committing thread, for lease grants under the dispatcher's lock.
#pragma once

#include <condition_variable>
#include <deque>
#include <functional>
#include <mutex>
#include <set>
#include <string>
#include <thread>

namespace autorig::server {

class ChangeFeed {
 public:
  using Handler = std::function<void(const std::string& job_id)>;

  explicit ChangeFeed(Handler handler);
  ~ChangeFeed();  // stop()
  ChangeFeed(const ChangeFeed&) = delete;
  ChangeFeed& operator=(const ChangeFeed&) = delete;

  void post(const std::string& job_id);
  // Returns once everything posted before the call has been handled.
  void flush();
  // Handles what is pending, then ends the thread; later posts are dropped.
  void stop();

 private:
  void run();

  Handler handler_;
  std::mutex mu_;
  std::condition_variable changed_;
  std::deque<std::string> order_;
  std::set<std::string> pending_;
  bool handling_ = false;
  bool stopping_ = false;
  bool stopped_ = false;
  std::thread thread_;
};

}  // namespace autorig::server
