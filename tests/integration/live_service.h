// The real thing on loopback for the end-to-end tests: rig-server on 127.0.0.1:0 with a
// temporary data directory and `mpirun -np N rig-worker` against it, as child processes
// (client/subprocess.h) that the fixture kills, restarts and tears down.
#pragma once

#include "client/service_client.h"
#include "client/subprocess.h"

#include <sys/types.h>

#include <chrono>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace autorig::itest {

struct LiveServiceOptions {
  int ranks = 2;
  std::vector<std::string> server_flags;  // extra rig-server flags ("--queue-depth", "1", …)
  std::vector<std::string> tokens;        // non-empty: a --tokens file with these
  std::string name = "svc";               // names the data directory and the logs
};

class LiveService {
 public:
  explicit LiveService(LiveServiceOptions options);
  ~LiveService();  // stops everything, removes the data directory unless a test failed

  // rig-server (health SERVING), then the pool (workers connected, from /metrics).
  void start();
  // rig-server alone: a fresh port the first time, the same port after a kill.
  void start_server();
  void start_workers();
  void kill_server();    // SIGKILL, reaped
  void stop_server();    // SIGTERM (graceful), reaped
  void stop_workers();   // the pool's process group, SIGTERM then SIGKILL
  // The rig-worker ranks (children of our mpirun) by rank.
  std::map<int, pid_t> worker_rank_pids() const;
  // SIGKILL of one rig-worker rank (a child of our mpirun); false if none was found.
  bool kill_worker_rank(int which = 1);
  // SIGKILL of mpirun itself, which then cannot stop its ranks.
  void kill_pool_launcher();
  // True once mpirun has exited (after a rank died, MPI takes the rest down).
  bool workers_exited();
  bool server_running();

  const std::string& address() const { return address_; }
  const std::string& metrics_address() const { return metrics_address_; }
  const std::string& data_dir() const { return data_dir_; }
  // A client of this server; `token` empty = none.
  std::unique_ptr<client::ServiceClient> client(const std::string& token = "", double timeout_seconds = 120) const;
  // Waits until /metrics shows `series` ≥ min (e.g. autorig_workers_connected ≥ 1).
  bool wait_metric_at_least(const std::string& series, double min, std::chrono::seconds timeout) const;
  // The tail of the server's and workers' logs, for a failure message.
  std::string logs_tail() const;

 private:
  LiveServiceOptions options_;
  std::string data_dir_, server_log_, worker_log_;
  int port_ = 0, metrics_port_ = 0;
  std::string address_, metrics_address_;
  client::ChildProcess server_, pool_;
};

// Paths of the binaries under test (set by tests/integration/integration.cmake).
std::string rig_server_binary();
std::string rig_worker_binary();
std::string rigctl_binary();

// A character to rig: the first VALID avatar in ../shared/data/valid, else a synthetic one
// (core/synth) written as GLB into `scratch_dir`.
std::string character_file(const std::string& scratch_dir);

// A small closed mesh as OBJ text (a subdivided box, `cells`² quads a side): valid input
// below any vertex limit.
std::string box_obj(int cells = 4);

// A process that exists and is not a zombie (/proc/PID/stat).
bool process_alive(pid_t pid);
// The processes whose parent is `parent`.
std::vector<pid_t> children_of(pid_t parent);
// Waits until none of `pids` is alive or `limit` passes; true if none is.
bool wait_until_gone(const std::vector<pid_t>& pids, std::chrono::milliseconds limit);

// Runs a command, returning its exit status (as a shell would: 128+signal) and stdout.
int run_command(const std::vector<std::string>& argv, std::string* out, double timeout_seconds = 300);

}  // namespace autorig::itest
