#include "client/serve_command.h"

#include "client/flag_value.h"
#include "client/http_get.h"
#include "client/service_client.h"
#include "client/subprocess.h"
#include "client/synth_command.h"

#include <nlohmann/json.hpp>
#include <openssl/rand.h>
#include <spdlog/spdlog.h>

#include <signal.h>
#include <stdexcept>
#include <unistd.h>

#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <thread>

namespace autorig::client {
namespace {

namespace fs = std::filesystem;
using std::chrono::milliseconds;
using Clock = std::chrono::steady_clock;

struct ServeConfig {
  std::string listen = "127.0.0.1:50051";
  std::string metrics = "127.0.0.1:9464";
  std::string data = "var";
  std::string tokens;
  std::string server_bin, worker_bin;
  int ranks = 2;
  double ready_timeout = 60;
  bool json = false;
};

ServeConfig parse(const std::vector<std::string>& args) {
  ServeConfig c;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    const auto value = [&]() -> const std::string& { return flag_value(args, i); };
    if (a == "--listen") c.listen = value();
    else if (a == "--metrics") c.metrics = value();
    else if (a == "--data") c.data = value();
    else if (a == "--tokens") c.tokens = value();
    else if (a == "--server-bin") c.server_bin = value();
    else if (a == "--worker-bin") c.worker_bin = value();
    else if (a == "--ranks") {
      c.ranks = static_cast<int>(parse_uint_option(a, value(), 64));
      if (c.ranks < 1) throw std::invalid_argument("--ranks wants at least 1");
    } else if (a == "--ready-timeout") c.ready_timeout = static_cast<double>(parse_uint_option(a, value(), 3600));
    else if (a == "--json") c.json = true;
    else throw std::invalid_argument("unknown option " + a);
  }
  if (c.listen.rfind(':') == std::string::npos) throw std::invalid_argument("--listen wants HOST:PORT");
  return c;
}

// "0.0.0.0:0" + port 41234 → "127.0.0.1:41234": the address a local client dials.
std::string dial_address(const std::string& listen, const std::string& port) {
  std::string host = listen.substr(0, listen.rfind(':'));
  if (host.empty() || host == "0.0.0.0" || host == "[::]" || host == "::") host = "127.0.0.1";
  return host + ":" + port;
}

std::string port_of(const std::string& addr) { return addr.substr(addr.rfind(':') + 1); }

// The first run of digits in the port file rig-server writes once it listens.
std::string read_port_file(const std::string& path) {
  std::ifstream f(path);
  std::string line;
  if (!std::getline(f, line) || f.eof()) return "";  // a complete line only
  std::string digits;
  for (char ch : line) {
    if (ch >= '0' && ch <= '9') digits += ch;
    else if (!digits.empty()) break;
  }
  return digits;
}

// Waits `timeout` for SIGINT/SIGTERM (blocked in this thread); 0 when none came.
int wait_signal(const sigset_t& set, milliseconds timeout) {
  timespec ts{static_cast<std::time_t>(timeout.count() / 1000), static_cast<long>(timeout.count() % 1000) * 1000000L};
  const int s = sigtimedwait(&set, nullptr, &ts);
  return s > 0 ? s : 0;
}

std::string locate(const std::string& given, const std::string& name, const std::string& sibling_dir) {
  if (!given.empty()) return given;
  const std::string here = executable_dir();
  const std::string found = find_executable({here + "/" + name, here + "/../" + sibling_dir + "/" + name});
  return found.empty() ? name : found;  // else PATH
}

std::vector<std::string> mpirun_command(const ServeConfig& c, const std::string& worker_bin,
                                        const std::string& server_addr) {
  std::vector<std::string> argv = {"mpirun"};
  if (::geteuid() == 0) argv.insert(argv.end(), {"--allow-run-as-root", "--oversubscribe"});
  else if (c.ranks > static_cast<int>(std::thread::hardware_concurrency())) argv.push_back("--oversubscribe");
  argv.insert(argv.end(), {"-np", std::to_string(c.ranks), worker_bin, "--server", server_addr});
  return argv;
}

// 128 random bits as hex, from OpenSSL's CSPRNG.
std::string random_worker_token() {
  unsigned char bytes[16];
  if (RAND_bytes(bytes, sizeof bytes) != 1) throw std::runtime_error("RAND_bytes failed");
  static constexpr char kHex[] = "0123456789abcdef";
  std::string out = "worker-";
  for (unsigned char b : bytes) out += {kHex[b >> 4], kHex[b & 15]};
  return out;
}

// The first token of a tokens file (server/auth.h: one a line, '#' comments, blanks ignored).
std::string first_token(const std::string& path) {
  std::ifstream f(path);
  for (std::string line; std::getline(f, line);) {
    const auto b = line.find_first_not_of(" \t\r");
    if (b == std::string::npos || line[b] == '#') continue;
    const auto e = line.find_last_not_of(" \t\r");
    return line.substr(b, e - b + 1);
  }
  return "";
}

std::string join(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : " ") + x;
  return s;
}

}  // namespace

int run_serve(const std::vector<std::string>& args) {
  const ServeConfig c = parse(args);
  // SIGINT/SIGTERM are taken with sigtimedwait; blocked before any thread exists so every
  // thread inherits the mask.  Children get default dispositions (subprocess.cpp).
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  fs::create_directories(c.data);
  const std::string data = fs::absolute(c.data).string();
  const std::string port_file = data + "/rig-server.port";
  const std::string metrics_port_file = data + "/rig-server.metrics-port";
  std::error_code ec;
  fs::remove(port_file, ec);
  fs::remove(metrics_port_file, ec);

  const std::string server_bin = locate(c.server_bin, "rig-server", "server");
  const std::string worker_bin = locate(c.worker_bin, "rig-worker", "worker");
  std::vector<std::string> server_argv = {server_bin, "--listen", c.listen, "--metrics", c.metrics,
                                          "--data", data, "--port-file", port_file,
                                          "--metrics-port-file", metrics_port_file};
  // With tokens, the workers get their own credential (rig-server refuses studio tokens on
  // WorkerService): a fresh random token, in the server's --worker-tokens file and in the
  // workers' --token-file, both readable by the owner only.
  const std::string worker_token_file = data + "/worker-token";
  if (!c.tokens.empty()) {
    if (first_token(c.tokens).empty()) throw CommandError(exit_code::kInvalidInput, c.tokens + ": no token in the file");
    {
      std::ofstream f(worker_token_file, std::ios::trunc);
      f << random_worker_token() << "\n";
    }
    fs::permissions(worker_token_file, fs::perms::owner_read | fs::perms::owner_write, ec);
    server_argv.insert(server_argv.end(), {"--tokens", c.tokens, "--worker-tokens", worker_token_file});
  }
  spdlog::info("event=serve_start server_bin={} worker_bin={} data={}", server_bin, worker_bin, data);
  SpawnOptions spawn_options;
  spawn_options.stdout_to_stderr = true;
  // A `rigctl serve` killed hard takes rig-server and mpirun with it (and mpirun's ranks die
  // with mpirun, rig_worker.cpp): no orphan pool keeps a core busy.
  spawn_options.die_with_parent = true;
  ChildProcess server = ChildProcess::spawn(server_argv, spawn_options);

  // The port it listens on, then health SERVING.
  const auto deadline = Clock::now() + std::chrono::milliseconds(static_cast<long long>(c.ready_timeout * 1000));
  std::string port = port_of(c.listen) == "0" ? "" : port_of(c.listen);
  std::string detail = "no port file yet";
  std::string addr;
  bool ready = false;
  while (Clock::now() < deadline) {
    if (const int s = wait_signal(signals, milliseconds(100))) {
      spdlog::info("event=serve_signal signal={} while=starting", s);
      server.stop(std::chrono::seconds(10));
      return 128 + s;
    }
    if (!server.running()) {
      std::fprintf(stderr, "rigctl serve: rig-server (%s) %s before it was ready\n", server_bin.c_str(),
                   server.describe().c_str());
      return exit_code::kFailure;
    }
    if (port.empty()) port = read_port_file(port_file);
    if (port.empty()) continue;
    addr = dial_address(c.listen, port);
    if (health_serving(make_channel(ConnectionOptions{addr, "", "", 1, false}), 1.0, &detail)) {
      ready = true;
      break;
    }
  }
  if (!ready) {
    std::fprintf(stderr, "rigctl serve: rig-server not SERVING within %.0f s (%s)\n", c.ready_timeout,
                 detail.c_str());
    server.stop(std::chrono::seconds(10));
    return exit_code::kUnavailable;
  }

  std::string metrics = c.metrics;
  if (port_of(c.metrics) == "0") {
    const std::string p = read_port_file(metrics_port_file);
    if (!p.empty()) metrics = dial_address(c.metrics, p);
  }

  std::vector<std::string> pool_argv = mpirun_command(c, worker_bin, addr);
  if (!c.tokens.empty()) pool_argv.insert(pool_argv.end(), {"--token-file", worker_token_file});
  spdlog::info("event=pool_start command=\"{}\"", join(pool_argv));
  ChildProcess pool = ChildProcess::spawn(pool_argv, spawn_options);

  // Ready when the pool has connected (autorig_workers_connected on /metrics): a Predict
  // sent before that would wait for it.
  bool pool_ready = false;
  const auto pool_deadline = Clock::now() + (deadline - Clock::now() > Clock::duration(0) ? deadline - Clock::now() : Clock::duration(0)) + std::chrono::seconds(30);
  while (Clock::now() < pool_deadline && pool.running() && server.running()) {
    if (const int s = wait_signal(signals, milliseconds(200))) {
      spdlog::info("event=serve_signal signal={} while=starting_pool", s);
      server.signal(SIGTERM);
      server.wait_for(std::chrono::seconds(15));
      server.stop(milliseconds(0));
      pool.stop(std::chrono::seconds(10));
      return 128 + s;
    }
    const auto page = http_get(metrics, "/metrics", 1.0);
    const auto workers = page ? prometheus_sample(page->body, "autorig_workers_connected") : std::nullopt;
    if (workers && *workers >= 1) {
      pool_ready = true;
      break;
    }
  }
  if (!pool_ready)
    spdlog::warn("event=pool_not_ready pool=\"{}\" metrics={} (serving anyway; Predict waits for workers)",
                 pool.describe(), metrics);

  if (c.json) {
    std::printf("%s\n", nlohmann::json{{"server", addr}, {"metrics", metrics}, {"data", data},
                                       {"ranks", c.ranks}, {"server_pid", server.pid()},
                                       {"mpirun_pid", pool.pid()}}.dump().c_str());
  } else {
    std::printf("rig-server listening on %s (metrics %s, data %s), %d worker ranks\n", addr.c_str(),
                metrics.c_str(), data.c_str(), c.ranks);
    std::printf("try: rigctl predict MESH -o out.glb --server %s   (Ctrl-C stops)\n", addr.c_str());
  }
  std::fflush(stdout);

  int restarts = 0;
  auto last_restart = Clock::now();
  int code = exit_code::kOk;
  for (;;) {
    if (const int s = wait_signal(signals, milliseconds(250))) {
      spdlog::info("event=serve_signal signal={} while=serving", s);
      code = 0;
      break;
    }
    if (!server.running()) {
      std::fprintf(stderr, "rigctl serve: rig-server %s\n", server.describe().c_str());
      code = exit_code::kFailure;
      break;
    }
    if (!pool.running()) {
      // Restart the pool; the server requeues what the old one held.  Give up after five
      // deaths in a row less than a minute apart (a pool that cannot start).
      pool.stop(milliseconds(0));
      restarts = Clock::now() - last_restart < std::chrono::minutes(1) ? restarts + 1 : 1;
      last_restart = Clock::now();
      spdlog::warn("event=pool_exited status=\"{}\" restart={}", pool.describe(), restarts);
      if (restarts > 5) {
        std::fprintf(stderr, "rigctl serve: the worker pool keeps dying (%s); stopping\n", pool.describe().c_str());
        code = exit_code::kFailure;
        break;
      }
      if (wait_signal(signals, std::chrono::seconds(1))) break;
      pool = ChildProcess::spawn(pool_argv, spawn_options);
    }
  }
  // The server first: it reports NOT_SERVING, drains with the workers still there, stops.
  server.signal(SIGTERM);
  if (!server.wait_for(std::chrono::seconds(30))) server.stop(milliseconds(0));
  pool.stop(std::chrono::seconds(10));
  spdlog::info("event=serve_stopped server=\"{}\" pool=\"{}\"", server.describe(), pool.describe());
  return code;
}

}  // namespace autorig::client
