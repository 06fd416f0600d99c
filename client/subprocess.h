// Child processes for `rigctl serve` and the integration tests: spawn in a process group of
// their own (a terminal's Ctrl-C reaches only the parent, which decides the order of
// shutdown), signal, wait with a timeout, kill.
#pragma once

#include <sys/types.h>

#include <chrono>
#include <optional>
#include <string>
#include <vector>

namespace autorig::client {

struct SpawnOptions {
  bool stdout_to_stderr = false;  // the child's stdout joins our stderr (keeps stdout for --json)
  std::string output_file;        // non-empty: the child's stdout and stderr go to this file (appended)
  std::string stdout_file;        // non-empty: only its stdout goes to this file (truncated)
  std::vector<std::string> env;   // extra NAME=VALUE entries on top of our environment
  // SIGKILL the child when this process dies (Linux PR_SET_PDEATHSIG), so a crashed test
  // leaves no server behind.  Tied to the spawning thread: spawn from one that lives on.
  bool die_with_parent = false;
};

class ChildProcess {
 public:
  ChildProcess() = default;
  // argv[0] is looked up in PATH when it has no '/'.  Throws std::runtime_error when the
  // process cannot be started.
  static ChildProcess spawn(const std::vector<std::string>& argv, const SpawnOptions& options = {});

  ChildProcess(ChildProcess&& other) noexcept;
  ChildProcess& operator=(ChildProcess&& other) noexcept;
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;
  // Kills (SIGKILL to the group) and reaps a child that is still running.
  ~ChildProcess();

  pid_t pid() const { return pid_; }
  bool running();  // reaps it if it exited
  // The wait status (as waitpid gives it) once the child has exited.
  std::optional<int> exit_status() const { return status_; }

  void signal(int sig);        // to the child only
  void signal_group(int sig);  // to its whole process group (mpirun and its ranks)
  // Waits until the child exits or `timeout` passes; true if it exited.
  bool wait_for(std::chrono::milliseconds timeout);
  // SIGTERM to the group, wait up to `grace`, then SIGKILL; always reaps.
  void stop(std::chrono::milliseconds grace);

  // "exited 0", "killed by signal 9", "running"
  std::string describe() const;

 private:
  explicit ChildProcess(pid_t pid) : pid_(pid) {}
  pid_t pid_ = -1;
  std::optional<int> status_;
};

// The directory holding the running executable (/proc/self/exe).
std::string executable_dir();

// The first existing, executable candidate, else "".
std::string find_executable(const std::vector<std::string>& candidates);

}  // namespace autorig::client
