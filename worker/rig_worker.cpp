// rig-worker: `mpirun -np N rig-worker --server ADDR`.  Rank 0 talks to rig-server's
// WorkerService; every rank computes (docs/worker.md).
#include "sandbox/assimp_sandbox.h"
#include "worker/artifact_client.h"
#include "worker/mpi_communicator.h"
#include "worker/worker_loop.h"
#include "worker/worker_options.h"

#include <absl/strings/ascii.h>
#include <spdlog/spdlog.h>

#include <atomic>
#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <pthread.h>
#include <sys/prctl.h>
#include <thread>
#include <unistd.h>

#ifndef AUTORIG_SOURCE_DIR
#define AUTORIG_SOURCE_DIR ""
#endif
#ifndef AUTORIG_VERSION
#define AUTORIG_VERSION "0.0.0"
#endif

namespace {

using namespace autorig;
using namespace autorig::worker;

int local_ranks(int world) {
  // OpenMPI tells each process how many ranks share its node.
  if (const char* s = std::getenv("OMPI_COMM_WORLD_LOCAL_SIZE")) {
    const int n = std::atoi(s);
    if (n > 0) return n;
  }
  return world;
}

std::string read_token(const std::string& path) {
  if (path.empty()) return "";
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot read --token-file " + path);
  // The server's tokens-file format: the first line that is not blank or a '#' comment, so
  // the same file can serve both.
  std::string line;
  while (std::getline(in, line)) {
    const std::string token(absl::StripAsciiWhitespace(line));
    if (!token.empty() && token.front() != '#') return token;
  }
  throw std::runtime_error("--token-file " + path + " holds no token");
}

std::string hostname() {
  char name[256] = {};
  if (::gethostname(name, sizeof name - 1) != 0) return "unknown";
  return name;
}

}  // namespace

int main(int argc, char** argv) {
  // SIGTERM/SIGINT go to one thread that sigwaits for them: blocked here, before MPI and gRPC
  // start threads, so every thread inherits the mask.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  // Under mpirun, a rank outlives nothing: if mpirun is killed hard it cannot stop its ranks,
  // and they would retry the server for ever, one of them spinning.  (Started by hand, a
  // worker does not die with its shell.)
  if (std::getenv("OMPI_COMM_WORLD_SIZE") != nullptr) ::prctl(PR_SET_PDEATHSIG, SIGKILL);

  MpiSession mpi(&argc, &argv);
  MpiCommunicator comm;
  spdlog::set_pattern(fmt::format("%Y-%m-%dT%H:%M:%S.%e %^%l%$ rank={} %v", comm.rank()));

  absl::StatusOr<WorkerOptions> options =
      parse_worker_options(std::vector<std::string>(argv + 1, argv + argc), AUTORIG_SOURCE_DIR);
  if (!options.ok() || options->help) {
    if (comm.rank() == 0) (options.ok() ? std::cout : std::cerr) << (options.ok() ? worker_usage() : std::string(options.status().message()) + "\n");
    return options.ok() ? 0 : 64;
  }
  spdlog::set_level(spdlog::level::from_str(options->log_level));
  // "{rank}" in --cache-dir: one cache per rank, as ranks on different hosts have.
  for (auto at = options->cache_dir.find("{rank}"); at != std::string::npos; at = options->cache_dir.find("{rank}"))
    options->cache_dir.replace(at, 6, std::to_string(comm.rank()));

  const int threads = threads_per_rank(options->threads_per_rank, std::thread::hardware_concurrency(),
                                       local_ranks(comm.size()));
  nn::ThreadPool pool(threads);
  const std::string rank_dir = (std::filesystem::path(options->cache_dir) / "scratch").string();
  predict::RiggerOptions rigger_options;  // the served recipe (core/predict/rigger.h)
  rigger_options.mirror_average = options->mirror_average;
  rigger_options.clouds = options->clouds;
  RiggerCache riggers(&pool, rank_dir, static_cast<std::size_t>(options->model_cache), rigger_options);
  PredictRunner predict(comm, riggers);
  // Dataset files in assimp's formats are read in rig-import, never in a rank.
  sandbox::SandboxLimits import_sandbox;
  import_sandbox.helper = options->import_helper.empty() ? sandbox::default_import_helper() : options->import_helper;
  import_sandbox.timeout = std::chrono::milliseconds(options->import_timeout_ms);
  import_sandbox.memory_bytes = options->import_memory_bytes;
  if (import_sandbox.helper.empty())
    spdlog::warn("event=import_helper_missing rank={} effect=\"FBX, COLLADA, PLY and STL dataset files are refused\"",
                 comm.rank());
  const mesh::ImportLimits dataset_import = sandbox::sandboxed(mesh::ImportLimits{}, import_sandbox);
  TrainRunnerOptions train_options;
  train_options.cache_dir = options->cache_dir;
  train_options.default_data = options->default_data;
  train_options.unpack.max_total_bytes = options->max_dataset_bytes;
  train_options.import = dataset_import;
  TrainRunner train(comm, &pool, train_options);
  spdlog::info("event=worker_start pid={} ranks={} local_ranks={} threads_per_rank={} cores={} server={} version={} "
               "cache_dir={} models_dir={} default_data={}",
               ::getpid(), comm.size(), local_ranks(comm.size()), threads, std::thread::hardware_concurrency(), options->server,
               AUTORIG_VERSION, options->cache_dir, options->models_dir, options->default_data);

  StopFlag stop;
  // Rank 0's connection; declared before the signal thread, which may reach the
  // coordinator, and destroyed after it has joined.
  std::unique_ptr<ServerLink> link;
  std::unique_ptr<ArtifactClient> artifacts;
  std::unique_ptr<ModelResolver> resolver;
  std::unique_ptr<Coordinator> coordinator_owner;
  std::atomic<Coordinator*> coordinator{nullptr};
  std::atomic<bool> exiting{false};
  std::thread signal_thread([&] {
    int sig = 0;
    while (sigwait(&signals, &sig) == 0) {
      if (exiting.load()) return;  // our own wake-up at exit
      spdlog::info("event=signal rank={} signal={} action={}", comm.rank(), sig,
                   comm.rank() == 0 ? "stop after the current work" : "wait for rank 0's stop");
      stop.request();
      if (Coordinator* c = coordinator.load()) c->cancel_pull();
    }
  });

  int code = 0;
  if (comm.rank() == 0) {
    try {
      LinkOptions link_options;
      link_options.address = options->server;
      link_options.token = read_token(options->token_file);
      link_options.tls_ca_file = options->tls_ca;
      link_options.max_message_bytes = options->max_message_bytes;
      absl::StatusOr<std::unique_ptr<ServerLink>> connected = ServerLink::connect(link_options);
      if (!connected.ok()) throw std::runtime_error(std::string(connected.status().message()));
      link = std::move(*connected);
      artifacts = std::make_unique<ArtifactClient>(
          *link, (std::filesystem::path(options->cache_dir) / "artifacts").string(), stop);
      resolver = std::make_unique<ModelResolver>(artifacts.get(), options->models_dir);
      CoordinatorOptions co;
      co.registration.set_hostname(hostname());
      co.registration.set_ranks(static_cast<std::uint32_t>(comm.size()));
      co.registration.set_threads_per_rank(static_cast<std::uint32_t>(threads));
      co.registration.set_version(AUTORIG_VERSION);
      co.pull_wait = std::chrono::milliseconds(options->pull_wait_ms);
      co.heartbeat_override = std::chrono::milliseconds(options->heartbeat_ms);
      co.stall_timeout = std::chrono::milliseconds(options->stall_timeout_ms);
      co.batch.cache_dir = options->cache_dir;  // batch-prediction jobs: jobs/<job>/<lease>/
      co.batch.unpack.max_total_bytes = options->max_dataset_bytes;
      co.batch.import = sandbox::sandboxed(co.batch.import, import_sandbox);
      coordinator_owner =
          std::make_unique<Coordinator>(comm, *link, predict, train, *resolver, *artifacts, stop, co);
      coordinator.store(coordinator_owner.get());
      if (stop.requested()) coordinator_owner->cancel_pull();
      code = coordinator_owner->run();
    } catch (const std::exception& e) {
      spdlog::critical("event=worker_failed error=\"{}\"", e.what());
      MPI_Abort(MPI_COMM_WORLD, 1);
    }
  } else {
    follow_commands(comm, predict, train);
  }
  exiting.store(true);
  pthread_kill(signal_thread.native_handle(), SIGTERM);
  signal_thread.join();
  spdlog::info("event=worker_exit rank={} code={}", comm.rank(), code);
  return code;
}
