#include "worker/status_text.h"
#include "worker/train_runner.h"

#include "core/train/trainer.h"
#include "worker/command.h"
#include "core/io/sha256.h"

#include <absl/strings/str_cat.h>
#include <spdlog/spdlog.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <unistd.h>

namespace autorig::worker {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr const char* kComplete = ".complete";

absl::StatusOr<std::string> read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat("cannot read ", path));
  std::ostringstream bytes;
  bytes << in.rdbuf();
  return bytes.str();
}

// Unpacks into <dir>.tmp-<pid> and renames it into place with a completion marker, so a
// crash never leaves a half dataset that looks complete.
absl::Status stage_into(const std::string& bytes, const std::string& name, const fs::path& dir,
                        const UnpackLimits& limits) {
  std::error_code ec;
  if (fs::exists(dir / kComplete, ec)) return absl::OkStatus();
  const fs::path tmp = dir.string() + ".tmp-" + std::to_string(::getpid());
  fs::remove_all(tmp, ec);
  absl::StatusOr<int> files = unpack_dataset(bytes, name, tmp.string(), limits);
  if (!files.ok()) {
    fs::remove_all(tmp, ec);
    return files.status();
  }
  std::ofstream(tmp / kComplete) << name << "\n";
  fs::remove_all(dir, ec);
  fs::rename(tmp, dir, ec);
  if (ec && !fs::exists(dir / kComplete)) return absl::InternalError(absl::StrCat("rename to ", dir.string(), ": ", ec.message()));
  fs::remove_all(tmp, ec);
  spdlog::info("event=dataset_staged name={} files={} dir={}", name, *files, dir.string());
  return absl::OkStatus();
}

// The job's results: its best and its last checkpoint (the periodic ones were uploaded
// too, and stay the job's artifacts, but are not its result).
std::vector<std::string> final_artifacts(const JobObserver& observer) {
  std::vector<std::string> ids;
  for (const std::string& id : {observer.best_artifact_id(), observer.last_artifact_id()})
    if (!id.empty() && (ids.empty() || ids.front() != id)) ids.push_back(id);
  return ids;
}

const char* state_name(v1::JobState s) { return v1::JobState_Name(s).c_str(); }

}  // namespace

std::string agree_on_error(train::Communicator& comm, const std::string& my_error) {
  const std::vector<std::string> errors = comm.gather(my_error, 0);
  std::string verdict;
  for (std::size_t r = 0; r < errors.size() && verdict.empty(); ++r)
    if (!errors[r].empty()) verdict = comm.size() > 1 ? absl::StrCat("rank ", r, ": ", errors[r]) : errors[r];
  comm.broadcast(verdict, 0);
  return verdict;
}

std::string TrainRunner::stage_dataset(const json& plan, const std::string& archive, std::string* data_dir) {
  const std::string key = plan["dataset"].value("key", "");
  if (key.empty()) {
    *data_dir = plan["dataset"].value("dir", "");
    std::error_code ec;
    if (data_dir->empty() || !fs::is_directory(*data_dir, ec))
      return absl::StrCat("default data directory '", *data_dir, "' does not exist on this rank");
    return "";
  }
  const fs::path dir = fs::path(options_.cache_dir) / "datasets" / key;
  *data_dir = dir.string();
  std::error_code ec;
  const bool have = fs::exists(dir / kComplete, ec);
  std::vector<double> need = {have ? 0.0 : 1.0};
  comm_.allreduce_sum(need);
  if (need[0] == 0) return "";
  // Some rank does not see rank 0's staged copy: rank 0 sends the archive once.
  std::string bytes;
  if (comm_.rank() == 0) {
    absl::StatusOr<std::string> read = read_file(archive);
    if (read.ok()) bytes = std::move(*read);  // empty bytes make the receivers fail below
  }
  comm_.broadcast(bytes, 0);
  if (have) return "";
  if (bytes.empty()) return "rank 0 could not send the dataset";
  if (absl::Status s = stage_into(bytes, plan["dataset"].value("name", "dataset.zip"), dir, options_.unpack); !s.ok())
    return std::string(s.message());
  return "";
}

TrainRunner::Outcome TrainRunner::collective(const json& plan, const std::string& archive,
                                             train::TrainObserver* observer) {
  Outcome outcome;
  const std::string job_id = plan.value("job_id", ""), lease_id = plan.value("lease_id", "");
  std::string data_dir;
  std::string error = stage_dataset(plan, archive, &data_dir);
  absl::StatusOr<train::TrainConfig> config = absl::UnknownError("not parsed");
  if (error.empty()) {
    json j = plan["config"];
    j["data"]["paths"] = json::array({data_dir});
    config = train::parse_train_config(j);
    if (!config.ok()) error = std::string(config.status().message());
  }
  outcome.error = agree_on_error(comm_, error);
  if (!outcome.error.empty()) return outcome;

  fs::path out = fs::path(options_.cache_dir) / "jobs" / job_id / lease_id;
  if (comm_.rank() != 0) out /= absl::StrCat("rank", comm_.rank());
  train::TrainEnvironment env;
  env.comm = &comm_;
  env.pool = pool_;
  env.import = options_.import;
  env.observer = comm_.rank() == 0 ? observer : nullptr;
  env.output_dir = out.string();
  // Every rank takes part in the resume (rank 0 reads the file and broadcasts the state).
  if (plan.value("resume", false)) env.resume_from = plan.value("resume_path", "");
  spdlog::info("event=training_started rank={} job={} lease={} data={} out={} threads={} resume={}", comm_.rank(),
               job_id, lease_id, data_dir, env.output_dir, pool_ ? pool_->threads() : 1,
               env.resume_from.value_or(""));
  absl::StatusOr<train::TrainResult> result = absl::UnknownError("not run");
  try {
    result = train::run_training(*config, env);
  } catch (const std::exception& e) {
    result = absl::InternalError(absl::StrCat("training threw: ", e.what()));
  }
  outcome.error = agree_on_error(comm_, result.ok() ? "" : std::string(result.status().message()));
  if (result.ok()) outcome.result = *result;
  // The checkpoints went to the server as they were written.
  std::error_code ec;
  fs::remove_all(out, ec);
  return outcome;
}

void TrainRunner::follow(const std::string& plan_json) {
  json plan = json::parse(plan_json, nullptr, false);
  // Rank 0 wrote it; a parse failure would be a build mismatch between ranks.
  if (plan.is_discarded() || !plan.is_object()) {
    spdlog::critical("event=bad_train_plan rank={}", comm_.rank());
    std::abort();
  }
  collective(plan, "", nullptr);
}

void TrainRunner::run_lease(const v1::JobLease& lease, JobContext& ctx) {
  const v1::Job& job = lease.job();
  const std::string& lease_id = lease.lease_id();
  ctx.lease->set_lease(lease_id);
  spdlog::info("event=job_leased job={} lease={} attempt={} resume_checkpoint={}", job.id(), lease_id, job.attempt(),
               lease.resume_checkpoint_artifact_id());
  const auto finish = [&](v1::JobState state, const std::string& error, const std::string& model_name,
                          const std::string& model_artifact, const std::vector<std::string>& artifacts,
                          const std::map<std::string, double>& metrics) {
    if (ctx.lease->lost()) {
      spdlog::warn("event=job_abandoned job={} lease={} reason=lease_lost", job.id(), lease_id);
      return;
    }
    v1::FinishJobRequest request;
    request.set_lease_id(lease_id);
    request.set_state(state);
    request.set_error(error);
    request.set_model_name(model_name);
    request.set_model_artifact_id(model_artifact);
    for (const std::string& a : artifacts) request.add_artifact_ids(a);
    request.mutable_metrics()->insert(metrics.begin(), metrics.end());
    const absl::Status s = ctx.finish(request);
    if (s.ok())
      spdlog::info("event=job_finished job={} lease={} state={} model_artifact={} error=\"{}\"", job.id(), lease_id,
                   state_name(state), model_artifact, error);
    else
      spdlog::warn("event=finish_failed job={} lease={} state={} code={} error=\"{}\"", job.id(), lease_id,
                   state_name(state), static_cast<int>(s.code()), status_text(s));
  };
  const auto fail = [&](const std::string& error) {
    spdlog::warn("event=job_failed job={} lease={} error=\"{}\"", job.id(), lease_id, error);
    finish(v1::JOB_STATE_FAILED, error, "", "", {}, {});
    ctx.lease->clear_lease();
  };
  if (!job.spec().has_train()) {
    fail("not a training job (batch prediction jobs run in worker/batch_predict_job.cpp)");
    return;
  }
  const v1::TrainJobSpec& spec = job.spec().train();

  // 1. Rank 0 alone: data, resume checkpoint, configuration.
  json plan = {{"job_id", job.id()}, {"lease_id", lease_id}};
  std::string archive;
  if (spec.dataset_id().empty()) {
    plan["dataset"] = {{"key", ""}, {"dir", options_.default_data}};
    std::error_code ec;
    if (options_.default_data.empty() || !fs::is_directory(options_.default_data, ec))
      return fail(absl::StrCat("the job names no dataset and the worker has no default data (--default-data '",
                               options_.default_data, "')"));
  } else {
    absl::StatusOr<std::string> path = ctx.artifacts->fetch(spec.dataset_id());
    if (!path.ok()) return fail(absl::StrCat("dataset ", spec.dataset_id(), ": ", path.status().message()));
    archive = *path;
    const v1::Artifact* described = ctx.artifacts->described(spec.dataset_id());
    std::string sha = described ? described->sha256() : "";
    std::string name = described ? described->name() : spec.dataset_id();
    absl::StatusOr<std::string> bytes = read_file(archive);
    if (!bytes.ok()) return fail(std::string(bytes.status().message()));
    if (sha.empty()) sha = io::sha256_hex(*bytes);
    plan["dataset"] = {{"key", sha}, {"name", name}};
    const fs::path dir = fs::path(options_.cache_dir) / "datasets" / sha;
    if (absl::Status s = stage_into(*bytes, name, dir, options_.unpack); !s.ok())
      return fail(absl::StrCat("dataset ", spec.dataset_id(), ": ", s.message()));
  }
  plan["resume"] = false;
  if (!lease.resume_checkpoint_artifact_id().empty()) {
    absl::StatusOr<std::string> path = ctx.artifacts->fetch(lease.resume_checkpoint_artifact_id());
    if (!path.ok()) return fail(absl::StrCat("resume checkpoint: ", path.status().message()));
    plan["resume"] = true;
    plan["resume_path"] = *path;
  }
  absl::StatusOr<json> config = train_config_json(spec, "");
  if (!config.ok()) return fail(std::string(config.status().message()));
  plan["config"] = *config;
  const std::string model_name = (*config)["model"].value("model", spec.model());

  // Cancelled, lost or shutting down while the data was fetched: the ranks need not start.
  if (ctx.lease->cancel_requested() || ctx.lease->lost() || ctx.shutdown->requested()) {
    if (ctx.lease->cancel_requested()) finish(v1::JOB_STATE_CANCELLED, "cancelled before training started", "", "", {}, {});
    else spdlog::info("event=job_not_started job={} lease={} lost={} shutdown={}", job.id(), lease_id, ctx.lease->lost(),
                      ctx.shutdown->requested());
    ctx.lease->clear_lease();
    return;
  }

  // 2. Every rank from here on.
  std::string command = encode_command({CommandKind::kTrain, plan.dump()});
  comm_.broadcast(command, 0);
  JobObserver observer(*ctx.sink, *ctx.lease, *ctx.shutdown, lease_id, job.id(), model_name);
  const Outcome outcome = collective(plan, archive, &observer);

  if (ctx.lease->lost()) {
    spdlog::warn("event=job_abandoned job={} lease={} reason=lease_lost", job.id(), lease_id);
  } else if (!outcome.error.empty()) {
    fail(outcome.error);
  } else if (outcome.result.outcome == train::TrainOutcome::kStopped) {
    if (ctx.lease->cancel_requested()) {
      finish(v1::JOB_STATE_CANCELLED, "cancelled", "", "", final_artifacts(observer), {});
    } else {
      spdlog::info("event=job_interrupted job={} lease={} step={} note=\"shutting down; the lease will expire and "
                   "the job resume from its last checkpoint\"",
                   job.id(), lease_id, outcome.result.steps_done);
    }
  } else {
    const std::string model_artifact =
        observer.best_artifact_id().empty() ? observer.last_artifact_id() : observer.best_artifact_id();
    if (model_artifact.empty()) {
      fail(absl::StrCat("no checkpoint reached the server: ", observer.upload_error().message()));
      return;
    }
    finish(v1::JOB_STATE_SUCCEEDED, "", model_name, model_artifact, final_artifacts(observer),
           outcome.result.best_metrics);
  }
  ctx.lease->clear_lease();
}

}  // namespace autorig::worker
