// rig-train: the trainer as a standalone program, one process per rank.
//
//   rig-train --config FILE.json --out DIR [--resume CKPT] [--threads N] [--set KEY=VALUE ...]
//   mpirun -np 2 rig-train --config FILE.json --out DIR          (data parallel)
//
// Every rank reads the config and the data; rank 0 writes DIR (checkpoints, metrics.jsonl,
// TensorBoard events) and logs.  SIGINT/SIGTERM: rank 0 stops after the current step, writes
// DIR/last.ckpt and exits 0; `--resume DIR/last.ckpt` continues exactly (docs/training.md).
// Threads per rank default to cores / ranks on the node (ranks × threads ≤ cores).
#include "core/io/bounded_json.h"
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
#include <string_view>
#include <utility>
#include <vector>
#include <thread>

namespace {

using namespace autorig;

volatile std::sig_atomic_t g_stop = 0;
extern "C" void on_signal(int) { g_stop = 1; }

constexpr const char* kUsage =
    "usage: rig-train --config FILE.json --out DIR [--resume CKPT] [--threads N] [--set KEY=VALUE ...]\n"
    "  --set  overrides one config key before parsing, dotted for nested keys; VALUE is JSON,\n"
    "         else a string (--set epochs=10 --set optim.lr=5e-4 --set skeleton_checkpoint=runs/a/best.ckpt)\n";

struct Args {
  std::string config, out;
  std::optional<std::string> resume;
  int threads = 0;  // 0 = cores / local ranks
  std::vector<std::pair<std::string, std::string>> overrides;  // --set KEY=VALUE, in order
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
    } else if (k == "--set" && (v = value()).ok()) {
      const auto eq = v->find('=');
      if (eq == std::string::npos || eq == 0) return absl::InvalidArgumentError("--set needs KEY=VALUE, got " + *v);
      a.overrides.emplace_back(v->substr(0, eq), v->substr(eq + 1));
    } else if (!v.ok()) return v.status();
    else return absl::InvalidArgumentError("unknown argument " + k);
  }
  if (a.config.empty() || a.out.empty()) return absl::InvalidArgumentError("--config and --out are required");
  return a;
}

// Applies `--set a.b=VALUE` to the config JSON: VALUE parsed as JSON, else taken as a string.  The
// config parser then checks the result like any other key (unknown keys are errors there).
absl::Status apply_override(nlohmann::json& j, const std::string& key, const std::string& value) {
  nlohmann::json* node = &j;
  std::string_view rest = key;
  while (true) {
    const auto dot = rest.find('.');
    const std::string part(rest.substr(0, dot));
    if (part.empty()) return absl::InvalidArgumentError("--set " + key + ": empty key part");
    if (!node->is_object()) return absl::InvalidArgumentError("--set " + key + ": " + part + " is not inside an object");
    node = &(*node)[part];
    if (dot == std::string_view::npos) break;
    rest.remove_prefix(dot + 1);
  }
  *node = nlohmann::json::accept(value) ? nlohmann::json::parse(value) : nlohmann::json(value);
  return absl::OkStatus();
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
  std::ifstream in(args->config, std::ios::binary);
  absl::StatusOr<nlohmann::json> parsed =
      in ? io::parse_bounded_json(std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()),
                                  args->config)
         : absl::InvalidArgumentError("cannot read " + args->config);
  if (!parsed.ok()) {
    if (comm.rank() == 0) spdlog::error("event=config_error file={} error=\"{}\"", args->config, std::string(parsed.status().message()));
    return 65;
  }
  nlohmann::json& j = *parsed;
  for (const auto& [key, value] : args->overrides) {
    if (auto s = apply_override(j, key, value); !s.ok()) {
      if (comm.rank() == 0) std::cerr << s.message() << "\n" << kUsage;
      return 64;
    }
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
