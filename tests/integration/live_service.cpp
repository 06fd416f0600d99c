#include "tests/integration/live_service.h"

#include "client/http_get.h"
#include "core/mesh/glb_export.h"
#include "core/synth/humanoid.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

namespace autorig::itest {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

std::string read_text(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::ostringstream s;
  s << f.rdbuf();
  return s.str();
}

// The port a server wrote ("41234\n"), or 0 while the file is absent or incomplete.
int read_port(const std::string& path) {
  const std::string text = read_text(path);
  if (text.find('\n') == std::string::npos) return 0;
  return std::atoi(text.c_str());
}

std::string tail(const std::string& path, std::size_t bytes) {
  const std::string t = read_text(path);
  return t.size() > bytes ? t.substr(t.size() - bytes) : t;
}

}  // namespace

std::string rig_server_binary() { return AUTORIG_RIG_SERVER; }
std::string rig_worker_binary() { return AUTORIG_RIG_WORKER; }
std::string rigctl_binary() { return AUTORIG_RIGCTL; }

LiveService::LiveService(LiveServiceOptions options) : options_(std::move(options)) {
  std::string tmpl = (fs::temp_directory_path() / ("autorig-itest-" + options_.name + "-XXXXXX")).string();
  if (!::mkdtemp(tmpl.data())) throw std::runtime_error("mkdtemp failed");
  data_dir_ = tmpl;
  server_log_ = data_dir_ + "/server.log";
  worker_log_ = data_dir_ + "/worker.log";
  if (!options_.tokens.empty()) {
    std::ofstream f(data_dir_ + "/tokens");
    for (const auto& t : options_.tokens) f << t << "\n";
    // The workers' own credential (rig-server --worker-tokens, rig-worker --token-file).
    std::ofstream w(data_dir_ + "/worker-token");
    w << "itest-worker-" << options_.name << "\n";
    options_.server_flags.insert(options_.server_flags.end(), {"--worker-tokens", data_dir_ + "/worker-token"});
  }
}

LiveService::~LiveService() {
  stop_server();
  stop_workers();
  const auto* info = ::testing::UnitTest::GetInstance();
  const bool failed = info && info->current_test_suite() && info->current_test_suite()->Failed();
  std::error_code ec;
  if (!failed) fs::remove_all(data_dir_, ec);
  else std::fprintf(stderr, "[live_service] kept %s (logs) after a failure\n", data_dir_.c_str());
}

void LiveService::start() {
  start_server();
  start_workers();
}

void LiveService::start_server() {
  const std::string port_file = data_dir_ + "/port", metrics_port_file = data_dir_ + "/metrics-port";
  std::error_code ec;
  fs::remove(port_file, ec);
  fs::remove(metrics_port_file, ec);
  std::vector<std::string> argv = {rig_server_binary(),
                                   "--listen", "127.0.0.1:" + std::to_string(port_),
                                   "--metrics", "127.0.0.1:" + std::to_string(metrics_port_),
                                   "--data", data_dir_ + "/data",
                                   "--port-file", port_file,
                                   "--metrics-port-file", metrics_port_file};
  if (!options_.tokens.empty()) argv.insert(argv.end(), {"--tokens", data_dir_ + "/tokens"});
  argv.insert(argv.end(), options_.server_flags.begin(), options_.server_flags.end());
  client::SpawnOptions spawn;
  spawn.output_file = server_log_;
  spawn.die_with_parent = true;
  server_ = client::ChildProcess::spawn(argv, spawn);

  const auto end = Clock::now() + std::chrono::seconds(60);
  while (Clock::now() < end && server_.running() && (read_port(port_file) == 0 || read_port(metrics_port_file) == 0))
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  port_ = read_port(port_file);
  metrics_port_ = read_port(metrics_port_file);
  if (port_ == 0)
    throw std::runtime_error("rig-server did not write its port (" + server_.describe() + "):\n" + logs_tail());
  address_ = "127.0.0.1:" + std::to_string(port_);
  metrics_address_ = "127.0.0.1:" + std::to_string(metrics_port_);
  const auto channel = client::make_channel(client::ConnectionOptions{address_, "", "", 5, false});
  std::string detail;
  while (Clock::now() < end && server_.running()) {
    if (client::health_serving(channel, 2.0, &detail)) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  throw std::runtime_error("rig-server at " + address_ + " not SERVING (" + detail + ", " + server_.describe() +
                           "):\n" + logs_tail());
}

void LiveService::start_workers() {
  std::vector<std::string> argv = {"mpirun"};
  if (::geteuid() == 0) argv.insert(argv.end(), {"--allow-run-as-root", "--oversubscribe"});
  else argv.push_back("--oversubscribe");
  argv.insert(argv.end(), {"-np", std::to_string(options_.ranks), rig_worker_binary(), "--server", address_,
                           "--cache-dir", data_dir_ + "/worker-cache", "--threads-per-rank", "1"});
  if (!options_.tokens.empty()) argv.insert(argv.end(), {"--token-file", data_dir_ + "/worker-token"});
  client::SpawnOptions spawn;
  spawn.output_file = worker_log_;
  spawn.die_with_parent = true;
  pool_ = client::ChildProcess::spawn(argv, spawn);
  if (!wait_metric_at_least("autorig_workers_connected", 1, std::chrono::seconds(90)))
    throw std::runtime_error("the worker pool did not connect (" + pool_.describe() + "):\n" + logs_tail());
}

void LiveService::kill_server() {
  server_.signal(SIGKILL);
  server_.wait_for(std::chrono::seconds(10));
}

void LiveService::stop_server() {
  server_.signal(SIGTERM);
  if (!server_.wait_for(std::chrono::seconds(20))) server_.stop(std::chrono::milliseconds(0));
}

void LiveService::stop_workers() { pool_.stop(std::chrono::seconds(10)); }

namespace {

// State and parent of a process from /proc/PID/stat (the fields after the command's ')').
bool read_stat(const std::string& pid, char* state, pid_t* ppid) {
  const std::string stat = read_text("/proc/" + pid + "/stat");
  const auto close = stat.rfind(')');
  if (close == std::string::npos || close + 2 >= stat.size()) return false;
  std::istringstream rest(stat.substr(close + 2));
  int parent = 0;
  rest >> *state >> parent;
  *ppid = parent;
  return static_cast<bool>(rest);
}

}  // namespace

bool process_alive(pid_t pid) {
  char state = 0;
  pid_t ppid = 0;
  return read_stat(std::to_string(pid), &state, &ppid) && state != 'Z';
}

std::vector<pid_t> children_of(pid_t parent) {
  std::vector<pid_t> children;
  for (const auto& entry : fs::directory_iterator("/proc")) {
    const std::string pid = entry.path().filename().string();
    if (pid.empty() || !std::all_of(pid.begin(), pid.end(), ::isdigit)) continue;
    char state = 0;
    pid_t ppid = 0;
    if (read_stat(pid, &state, &ppid) && ppid == parent) children.push_back(std::stoi(pid));
  }
  return children;
}

bool wait_until_gone(const std::vector<pid_t>& pids, std::chrono::milliseconds limit) {
  const auto end = std::chrono::steady_clock::now() + limit;
  for (;;) {
    const bool any = std::any_of(pids.begin(), pids.end(), process_alive);
    if (!any) return true;
    if (std::chrono::steady_clock::now() >= end) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
}

std::map<int, pid_t> LiveService::worker_rank_pids() const {
  // Ranks are children of our mpirun; OMPI_COMM_WORLD_RANK in their environment says which.
  std::map<int, pid_t> ranks;
  for (const pid_t pid : children_of(pool_.pid())) {
    std::istringstream vars(read_text("/proc/" + std::to_string(pid) + "/environ"));
    for (std::string var; std::getline(vars, var, '\0');)
      if (var.rfind("OMPI_COMM_WORLD_RANK=", 0) == 0) ranks[std::stoi(var.substr(21))] = pid;
  }
  return ranks;
}

bool LiveService::kill_worker_rank(int which) {
  const std::map<int, pid_t> ranks = worker_rank_pids();
  const auto it = ranks.find(which);
  if (it == ranks.end()) return false;
  ::kill(it->second, SIGKILL);
  return true;
}

void LiveService::kill_pool_launcher() { ::kill(pool_.pid(), SIGKILL); }

bool LiveService::workers_exited() { return !pool_.running(); }
bool LiveService::server_running() { return server_.running(); }

std::unique_ptr<client::ServiceClient> LiveService::client(const std::string& token, double timeout_seconds) const {
  return std::make_unique<client::ServiceClient>(client::ConnectionOptions{address_, token, "", timeout_seconds, false});
}

bool LiveService::wait_metric_at_least(const std::string& series, double min, std::chrono::seconds timeout) const {
  const auto end = Clock::now() + timeout;
  while (Clock::now() < end) {
    if (const auto page = client::http_get(metrics_address_, "/metrics", 2.0))
      if (const auto v = client::prometheus_sample(page->body, series); v && *v >= min) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  return false;
}

std::string LiveService::logs_tail() const {
  return "--- server log (" + server_log_ + ") ---\n" + tail(server_log_, 3000) + "\n--- worker log (" +
         worker_log_ + ") ---\n" + tail(worker_log_, 3000);
}

std::string character_file(const std::string& scratch_dir) {
  std::error_code ec;
  std::vector<fs::path> glbs;
  for (const auto& e : fs::directory_iterator(AUTORIG_SHARED_DATA_DIR "/valid", ec))
    if (e.path().extension() == ".glb") glbs.push_back(e.path());
  if (!glbs.empty()) return std::min_element(glbs.begin(), glbs.end())->string();
  synth::HumanoidGenerator generator(synth::SynthOptions{});
  const synth::SyntheticCharacter c = generator.generate(7);
  const std::string path = scratch_dir + "/synthetic-7.glb";
  if (!mesh::write_glb(path, c.asset, c.rig).ok()) throw std::runtime_error("cannot write " + path);
  return path;
}

std::string box_obj(int cells) {
  // Six faces of a 0.5 × 1.8 × 0.3 box, each a (cells+1)² grid of vertices.
  std::ostringstream obj;
  const float size[3] = {0.5f, 1.8f, 0.3f};
  int base = 1;
  for (int axis = 0; axis < 3; ++axis)
    for (int side = 0; side < 2; ++side) {
      const int u = (axis + 1) % 3, v = (axis + 2) % 3;
      for (int i = 0; i <= cells; ++i)
        for (int j = 0; j <= cells; ++j) {
          float p[3];
          p[axis] = (side ? 0.5f : -0.5f) * size[axis];
          p[u] = (static_cast<float>(i) / static_cast<float>(cells) - 0.5f) * size[u];
          p[v] = (static_cast<float>(j) / static_cast<float>(cells) - 0.5f) * size[v];
          obj << "v " << p[0] << " " << p[1] << " " << p[2] << "\n";
        }
      for (int i = 0; i < cells; ++i)
        for (int j = 0; j < cells; ++j) {
          const int a = base + i * (cells + 1) + j, b = a + 1, c = a + cells + 1, d = c + 1;
          obj << "f " << a << " " << c << " " << d << "\nf " << a << " " << d << " " << b << "\n";
        }
      base += (cells + 1) * (cells + 1);
    }
  return obj.str();
}

int run_command(const std::vector<std::string>& argv, std::string* out, double timeout_seconds) {
  std::string tmpl = (fs::temp_directory_path() / "autorig-itest-out-XXXXXX").string();
  const int fd = ::mkstemp(tmpl.data());
  if (fd >= 0) ::close(fd);
  client::SpawnOptions spawn;
  spawn.stdout_file = tmpl;
  spawn.die_with_parent = true;
  client::ChildProcess child = client::ChildProcess::spawn(argv, spawn);
  if (!child.wait_for(std::chrono::milliseconds(static_cast<long long>(timeout_seconds * 1000)))) child.stop(std::chrono::seconds(2));
  if (out) *out = read_text(tmpl);
  std::error_code ec;
  fs::remove(tmpl, ec);
  const int st = child.exit_status().value_or(-1);
  if (WIFEXITED(st)) return WEXITSTATUS(st);
  if (WIFSIGNALED(st)) return 128 + WTERMSIG(st);
  return -1;
}

}  // namespace autorig::itest
