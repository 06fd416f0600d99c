// `rigctl serve` killed hard (SIGKILL: no chance to stop anything) takes rig-server, mpirun
// and the ranks with it.  Before, the pool was left behind, retrying a server that was gone,
// rank 1 spinning at 100 % of a core; two such orphans halved every figure on the machine.
#include "tests/integration/live_service.h"

#include <nlohmann/json.hpp>
#include <gtest/gtest.h>

#include <signal.h>
#include <stdlib.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <thread>

namespace autorig::itest {
namespace {

namespace fs = std::filesystem;

TEST(ServeE2E, AServeKilledHardLeavesNothingRunning) {
  char tmpl[] = "/tmp/autorig-itest-serve-XXXXXX";
  ASSERT_NE(::mkdtemp(tmpl), nullptr);
  const fs::path dir = tmpl;
  client::SpawnOptions options;
  options.stdout_file = (dir / "serve.json").string();
  client::ChildProcess serve = client::ChildProcess::spawn(
      {rigctl_binary(), "serve", "--listen", "127.0.0.1:0", "--metrics", "127.0.0.1:0", "--data",
       (dir / "data").string(), "--ranks", "2", "--json"},
      options);
  nlohmann::json ready;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (ready.is_null() && std::chrono::steady_clock::now() < deadline && serve.running()) {
    std::ifstream in(dir / "serve.json");
    std::string line;
    if (std::getline(in, line) && !line.empty()) ready = nlohmann::json::parse(line, nullptr, false);
    if (ready.is_discarded()) ready = nullptr;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ASSERT_TRUE(ready.is_object()) << "rigctl serve did not get ready";
  const pid_t server = ready.at("server_pid").get<pid_t>(), mpirun = ready.at("mpirun_pid").get<pid_t>();
  std::vector<pid_t> everything = children_of(mpirun);  // the ranks
  EXPECT_EQ(everything.size(), 2u);
  everything.push_back(server);
  everything.push_back(mpirun);

  ::kill(serve.pid(), SIGKILL);
  wait_until_gone(everything, std::chrono::seconds(15));
  for (pid_t pid : everything) {
    EXPECT_FALSE(process_alive(pid)) << "pid " << pid << " outlived rigctl serve";
    if (process_alive(pid)) ::kill(pid, SIGKILL);  // leave the machine clean for what runs next
  }
  serve.running();  // reaps it
  std::error_code ec;
  fs::remove_all(dir, ec);
}

}  // namespace
}  // namespace autorig::itest
