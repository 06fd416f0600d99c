#include "worker/worker_options.h"

#include <absl/strings/numbers.h>
#include <absl/strings/str_cat.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>

namespace autorig::worker {
namespace fs = std::filesystem;

std::string worker_usage() {
  return "usage: mpirun -np N rig-worker --server HOST:PORT [options]\n"
         "  --token-file F        bearer token for the server (one line)\n"
         "  --tls-ca F            PEM root certificates (TLS); plaintext without\n"
         "  --threads-per-rank N  compute threads per rank (default max(1, cores / local ranks))\n"
         "  --models-dir D        builtin checkpoints <name>.ckpt (default <repo>/models)\n"
         "  --cache-dir D         artifacts, datasets, job work dirs (default $TMPDIR/autorig-worker;\n"
         "                        \"{rank}\" in D is replaced by the rank: one cache per rank)\n"
         "  --default-data D      data of jobs without a dataset (default <repo>/../shared/data/valid)\n"
         "  --model-cache N       model pairs kept loaded per rank (default 2)\n"
         "  --mirror-average on|off  test-time symmetry: the networks also see the mirrored\n"
         "                        cloud, twice the network work (default on)\n"
         "  --clouds K            test-time resampling: each mesh sampled as K clouds, the\n"
         "                        joints averaged, K times the network work (default 4)\n"
         "  --pull-wait-ms MS     long-poll wait (default 20000)\n"
         "  --heartbeat-ms MS     heartbeat interval (default: the server's)\n"
         "  --stall-timeout-ms MS a job that reports nothing this long gives its lease up, so the\n"
         "                        server requeues it (default 600000; 0 = never)\n"
         "  --max-message-bytes N gRPC message limit (default 268435456)\n"
         "  --max-dataset-bytes N unpacked dataset limit (default 8 GiB)\n"
         "  --import-helper P     rig-import, which reads FBX/COLLADA/PLY/STL dataset files in a\n"
         "                        sandbox (default: next to rig-worker, else this build's)\n"
         "  --import-timeout-ms MS  a dataset file rig-import has not read by then fails (default 30000)\n"
         "  --import-memory-bytes N rig-import's address-space limit (default 4 GiB)\n"
         "  --log-level L         trace|debug|info|warn|error (default info)\n";
}

int threads_per_rank(int requested, unsigned cores, int local_ranks) {
  if (requested > 0) return requested;
  return std::max(1, static_cast<int>(cores) / std::max(1, local_ranks));
}

absl::StatusOr<WorkerOptions> parse_worker_options(const std::vector<std::string>& args,
                                                   const std::string& source_dir) {
  WorkerOptions o;
  std::error_code ec;
  if (!source_dir.empty()) {
    o.models_dir = (fs::path(source_dir) / "models").string();
    const fs::path data = fs::path(source_dir) / ".." / "shared" / "data" / "valid";
    if (fs::is_directory(data, ec)) o.default_data = fs::weakly_canonical(data, ec).string();
  }
  const char* tmp = std::getenv("TMPDIR");
  o.cache_dir = (fs::path(tmp != nullptr && *tmp ? tmp : "/tmp") / "autorig-worker").string();

  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a == "--help" || a == "-h") {
      o.help = true;
      continue;
    }
    if (i + 1 >= args.size()) return absl::InvalidArgumentError(absl::StrCat(a, ": needs a value (or unknown flag)"));
    const std::string& v = args[++i];
    const auto number = [&](auto* out, auto lo) -> absl::Status {
      std::int64_t n = 0;
      if (!absl::SimpleAtoi(v, &n) || n < static_cast<std::int64_t>(lo))
        return absl::InvalidArgumentError(absl::StrCat(a, ": '", v, "' is not an integer >= ", lo));
      *out = static_cast<std::remove_pointer_t<decltype(out)>>(n);
      return absl::OkStatus();
    };
    absl::Status s;
    if (a == "--server") o.server = v;
    else if (a == "--token-file") o.token_file = v;
    else if (a == "--tls-ca") o.tls_ca = v;
    else if (a == "--threads-per-rank") s = number(&o.threads_per_rank, 1);
    else if (a == "--models-dir") o.models_dir = v;
    else if (a == "--cache-dir") o.cache_dir = v;
    else if (a == "--default-data") o.default_data = v;
    else if (a == "--model-cache") s = number(&o.model_cache, 1);
    else if (a == "--mirror-average") {
      if (v != "on" && v != "off") s = absl::InvalidArgumentError(absl::StrCat(a, ": '", v, "' is not on or off"));
      o.mirror_average = v == "on";
    }
    else if (a == "--clouds") {
      s = number(&o.clouds, 1);
      if (s.ok() && o.clouds > predict::kMaxClouds)
        s = absl::InvalidArgumentError(absl::StrCat(a, ": at most ", predict::kMaxClouds, " clouds"));
    } else if (a == "--pull-wait-ms") s = number(&o.pull_wait_ms, 0);
    else if (a == "--heartbeat-ms") s = number(&o.heartbeat_ms, 0);
    else if (a == "--stall-timeout-ms") s = number(&o.stall_timeout_ms, 0);
    else if (a == "--max-message-bytes") s = number(&o.max_message_bytes, 1024);
    else if (a == "--max-dataset-bytes") s = number(&o.max_dataset_bytes, 1);
    else if (a == "--import-helper") o.import_helper = v;
    else if (a == "--import-timeout-ms") s = number(&o.import_timeout_ms, 1);
    else if (a == "--import-memory-bytes") s = number(&o.import_memory_bytes, 64 << 20);
    else if (a == "--log-level") o.log_level = v;
    else return absl::InvalidArgumentError(absl::StrCat("unknown flag ", a, "\n", worker_usage()));
    if (!s.ok()) return s;
  }
  if (o.help) return o;
  if (o.server.empty()) return absl::InvalidArgumentError(absl::StrCat("--server is required\n", worker_usage()));
  o.pull_wait_ms = std::min<std::int64_t>(o.pull_wait_ms, 30'000);
  return o;
}

}  // namespace autorig::worker
