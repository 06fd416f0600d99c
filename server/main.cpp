// rig-server: see cli.h for the flags and docs/server.md for everything else.
// SIGTERM / SIGINT start the graceful shutdown (server.h).
#include "server/cli.h"
#include "server/server.h"

#include "server/log_format.h"

#include <spdlog/spdlog.h>

#include <csignal>
#include <cstdio>
#include <string>
#include <vector>

#ifndef AUTORIG_DEFAULT_MODELS_DIR
#define AUTORIG_DEFAULT_MODELS_DIR ""
#endif

int main(int argc, char** argv) {
  using namespace autorig::server;
  const std::vector<std::string> args(argv + 1, argv + argc);
  absl::StatusOr<ServerOptions> options = parse_command_line(args, AUTORIG_DEFAULT_MODELS_DIR);
  if (!options.ok()) {
    if (options.status().code() == absl::StatusCode::kNotFound) {  // --help
      std::fputs(std::string(options.status().message()).c_str(), stdout);
      return 0;
    }
    std::fprintf(stderr, "rig-server: %s\n%s", std::string(options.status().message()).c_str(), usage().c_str());
    return 2;
  }
  spdlog::set_level(spdlog::level::from_str(options->log_level));
  spdlog::set_pattern("%Y-%m-%dT%H:%M:%S.%eZ %^%l%$ %v", spdlog::pattern_time_type::utc);

  // Signals are taken by sigwait on this thread; every thread started later inherits the mask.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  absl::StatusOr<std::unique_ptr<RigServer>> server = RigServer::start(*options);
  if (!server.ok()) {
    spdlog::critical("event=start_failed error=\"{}\"", server.status().message());
    return 1;
  }
  std::printf("rig-server listening on port %d (metrics port %d)\n", (*server)->port(), (*server)->metrics_port());
  std::fflush(stdout);

  int signal_number = 0;
  sigwait(&signals, &signal_number);
  spdlog::info("event=signal signal={}", signal_number == SIGTERM ? "SIGTERM" : "SIGINT");
  (*server)->shutdown();
  server->reset();
  return 0;
}
