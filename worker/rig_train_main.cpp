// rig-train: the trainer as a standalone program, one process per rank.
//
//   rig-train --config FILE.json --out DIR [--resume CKPT] [--threads N]
//   mpirun -np 2 rig-train --config FILE.json --out DIR          (data parallel)
//
// Every rank reads the config and the data; rank 0 writes DIR (checkpoints, metrics.jsonl,
// TensorBoard events) and logs.  SIGINT/SIGTERM: rank 0 stops after the current step, writes
// DIR/last.ckpt and exits 0; `--resume DIR/last.ckpt` continues exactly (docs/training.md).
// Threads per rank default to cores / ranks on the node (ranks × threads ≤ cores).
#include "core/nn/thread_pool.h"
#include "core/train/trainer.h"
#include "worker/mpi_communicator.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <csignal>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <sstream>
#include <thread>

namespace {

using namespace autorig;

volatile std::sig_atomic_t g_stop = 0;
extern "C" void on_signal(int) { g_stop = 1; }

constexpr const char* kUsage =
    "usage: rig-train --config FILE.json --out DIR [--resume CKPT] [--threads N]\n";

struct Args {
  std::string config, out;
  std::optional<std::string> resume;
  int threads = 0;  // 0 = cores / local ranks
};

absl::StatusOr<Args> parse_args(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    const std::string k = argv[i];
    auto value = [&]() -> absl::StatusOr<std::string> {
      if (i + 1 >= argc) return absl::InvalidArgumentError(k + " needs a value");
      return std::string(argv[++i]);
    };
    absl::StatusOr<std::string> v;
    if (k == "--config" && (v = value()).ok()) a.config = *v;
    else if (k == "--out" && (v = value()).ok()) a.out = *v;
    else if (k == "--resume" && (v = value()).ok()) a.resume = *v;
    else if (k == "--threads" && (v = value()).ok()) {
      a.threads = std::atoi(v->c_str());
      if (a.threads < 1) return absl::InvalidArgumentError("--threads must be >= 1");
    } else if (!v.ok()) return v.status();
    else return absl::InvalidArgumentError("unknown argument " + k);
  }
  if (a.config.empty() || a.out.empty()) return absl::InvalidArgumentError("--config and --out are required");
  return a;
}

std::string format_values(const std::map<std::string, double>& values) {
  std::string s;
  for (const auto& [k, v] : values) s += fmt::format(" {}={:.6g}", k, v);
  return s;
}

// Rank 0's log lines and the stop signal.
class LogObserver final : public train::TrainObserver {
 public:
  void on_step(const train::StepReport& r) override {
    spdlog::info("event=train_step epoch={} step={}/{}{}", r.epoch, r.step, r.steps, format_values(r.values));
  }
  void on_epoch(const train::EpochReport& r) override {
    spdlog::info("event=train_epoch epoch={}/{} step={} seconds={:.3f} train:{} validation:{}", r.epoch + 1, r.epochs,
                 r.step, r.seconds, format_values(r.train), format_values(r.validation));
  }
  void on_checkpoint(const train::CheckpointReport& r) override {
    spdlog::info("event=checkpoint path={} epoch={} step={} best={}", r.path, r.epoch, r.step, r.best);
  }
  void on_warning(const std::string& w) override { spdlog::warn("{}", w); }
  bool stop_requested() override { return g_stop != 0; }
};

int local_ranks(int world) {
  if (const char* s = std::getenv("OMPI_COMM_WORLD_LOCAL_SIZE")) {
    const int n = std::atoi(s);
    if (n > 0) return n;
  }
  return world;
}

}  // namespace

int main(int argc, char** argv) {
  worker::MpiSession mpi(&argc, &argv);
  worker::MpiCommunicator comm;
  spdlog::set_pattern(fmt::format("%Y-%m-%dT%H:%M:%S.%e %^%l%$ rank={} %v", comm.rank()));
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);

  auto args = parse_args(argc, argv);
  if (!args.ok()) {
    if (comm.rank() == 0) std::cerr << args.status().message() << "\n" << kUsage;
    return 64;
  }
  std::ifstream in(args->config);
  nlohmann::json j;
  try {
    if (!in) throw std::runtime_error("cannot read " + args->config);
    j = nlohmann::json::parse(in);
  } catch (const std::exception& e) {
    if (comm.rank() == 0) spdlog::error("event=config_error file={} error=\"{}\"", args->config, e.what());
    return 65;
  }
  auto config = train::parse_train_config(j);
  if (!config.ok()) {
    if (comm.rank() == 0) spdlog::error("event=config_error file={} error=\"{}\"", args->config, std::string(config.status().message()));
    return 65;
  }
  const unsigned cores = std::max(1u, std::thread::hardware_concurrency());
  const int threads = args->threads > 0 ? args->threads : std::max(1, static_cast<int>(cores) / local_ranks(comm.size()));
  nn::ThreadPool pool(threads);
  LogObserver observer;
  train::TrainEnvironment env;
  env.comm = &comm;
  env.pool = &pool;
  env.observer = comm.rank() == 0 ? &observer : nullptr;
  env.output_dir = args->out;
  env.resume_from = args->resume;
  if (comm.rank() == 0)
    spdlog::info("event=train_start config={} out={} ranks={} threads_per_rank={} cores={} mode={} model={} resume={}",
                 args->config, args->out, comm.size(), threads, cores, train::mode_name(config->mode),
                 config->model.model, args->resume.value_or(""));
  auto result = train::run_training(*config, env);
  if (!result.ok()) {
    spdlog::error("event=train_failed error=\"{}\"", std::string(result.status().message()));
    return 1;
  }
  if (comm.rank() == 0)
    spdlog::info("event=train_done outcome={} epochs={} steps={} last={} best={}{}",
                 result->outcome == train::TrainOutcome::kCompleted ? "completed" : "stopped", result->epochs_done,
                 result->steps_done, result->last_checkpoint, result->best_checkpoint,
                 format_values(result->best_metrics));
  return 0;
}
