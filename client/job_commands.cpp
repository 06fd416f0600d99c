#include "client/job_commands.h"

#include "client/artifact_commands.h"
#include "client/flag_value.h"
#include "client/job_watch.h"
#include "client/service_client.h"
#include "client/synth_command.h"
#include "core/io/bounded_json.h"

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include <cstdio>
#include <ctime>
#include <filesystem>
#include <random>
#include <thread>

namespace autorig::client {
namespace {

namespace fs = std::filesystem;
namespace v1 = autorig::v1;

double parse_positive(const std::string& flag, const std::string& v) {
  char* end = nullptr;
  const double x = std::strtod(v.c_str(), &end);
  if (end == v.c_str() || *end || !(x > 0)) throw std::invalid_argument(flag + " wants a number > 0, got \"" + v + "\"");
  return x;
}

std::string when(std::int64_t unix_ms) {
  if (unix_ms <= 0) return "-";
  const std::time_t t = static_cast<std::time_t>(unix_ms / 1000);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%d %H:%M:%S", &tm);
  return buf;
}

std::string job_model(const v1::Job& j) {
  if (j.spec().has_train()) return j.spec().train().model();
  if (j.spec().has_batch_predict()) return "batch:" + j.spec().batch_predict().dataset_id();
  return "-";
}

}  // namespace

int follow_job(ServiceClient& client, const std::string& job_id, std::uint64_t after, bool json, v1::Job* final_job) {
  v1::Job job;
  {
    v1::GetJobRequest get;
    get.set_job_id(job_id);
    auto ctx = client.context();
    client.check(client.stub().GetJob(ctx.get(), get, &job), "GetJob " + job_id);
  }
  ProgressView view(job);
  WatchOptions options;
  options.after_sequence = after;
  const WatchOutcome outcome = watch_job(client, job_id, options, [&](const v1::JobEvent& e) {
    if (json) {
      std::printf("%s\n", to_json_line(e).c_str());
      std::fflush(stdout);
    } else {
      view.on_event(e);
    }
  });
  view.finish();
  const v1::Job& end = outcome.job;
  if (json) {
    std::printf("%s\n", to_json_line(end).c_str());
  } else {
    std::printf("job %s %s after %d attempt(s), %llu events%s%s\n", end.id().c_str(), state_name(end.state()).c_str(),
                end.attempt(), static_cast<unsigned long long>(outcome.last_sequence),
                end.error().empty() ? "" : ": ", end.error().c_str());
    for (const auto& a : end.artifacts())
      std::printf("  %s %s %s (%llu bytes)\n", a.kind().c_str(), a.id().c_str(), a.name().c_str(),
                  static_cast<unsigned long long>(a.bytes()));
  }
  if (outcome.reconnects) spdlog::info("event=watch_done job={} reconnects={} gaps={}", job_id, outcome.reconnects, outcome.gaps);
  if (final_job != nullptr) *final_job = end;
  return end.state() == v1::JOB_STATE_SUCCEEDED ? exit_code::kOk : exit_code::kJobNotSucceeded;
}

std::string random_idempotency_key(const std::string& prefix) {
  std::random_device rd;
  static const char* kHex = "0123456789abcdef";
  std::string k = prefix;
  for (int i = 0; i < 32; ++i) k += kHex[rd() & 15];
  return k;
}

v1::SubmitJobResponse submit_job(ServiceClient& client, const v1::SubmitJobRequest& request) {
  v1::SubmitJobResponse response;
  for (int attempt = 1;; ++attempt) {
    auto ctx = client.context();
    const grpc::Status st = client.stub().SubmitJob(ctx.get(), request, &response);
    if (st.ok()) return response;
    if (st.error_code() != grpc::StatusCode::UNAVAILABLE || attempt >= 4) client.check(st, "SubmitJob");
    spdlog::warn("event=submit_retry key={} attempt={} error=\"{}\"", request.idempotency_key(), attempt,
                 st.error_message());
    std::this_thread::sleep_for(std::chrono::milliseconds(500 * attempt));
  }
}

int run_train(const std::vector<std::string>& raw) {
  std::vector<std::string> args = raw;
  const ConnectionOptions conn = take_connection_options(args);
  v1::TrainJobSpec spec;
  std::string dataset, key;
  bool detach = false;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    const auto value = [&]() -> const std::string& { return flag_value(args, i); };
    if (a == "--model") spec.set_model(value());
    else if (a == "--dataset") dataset = value();
    else if (a == "--epochs") spec.set_epochs(static_cast<std::uint32_t>(parse_uint_option(a, value(), 1'000'000)));
    else if (a == "--batch-size") spec.set_batch_size(static_cast<std::uint32_t>(parse_uint_option(a, value(), 65536)));
    else if (a == "--lr") spec.set_learning_rate(parse_positive(a, value()));
    else if (a == "--seed") spec.set_seed(parse_uint_option(a, value(), ~std::uint64_t{0}));
    else if (a == "--checkpoint-every")
      spec.set_checkpoint_every_steps(static_cast<std::uint32_t>(parse_uint_option(a, value(), 1'000'000'000)));
    else if (a == "--config") {
      const std::string path = value();
      absl::StatusOr<nlohmann::json> parsed = io::parse_bounded_json(read_file_bytes(path), path);
      if (!parsed.ok()) throw CommandError(exit_code::kInvalidInput, std::string(parsed.status().message()));
      const nlohmann::json& j = *parsed;
      if (!j.is_object()) throw CommandError(exit_code::kInvalidInput, path + ": the trainer config is a JSON object");
      spec.set_config_json(j.dump());
    } else if (a == "--idempotency-key") key = value();
    else if (a == "--detach") detach = true;
    else throw std::invalid_argument("unknown option " + a);
  }
  if (spec.model().empty()) throw std::invalid_argument("--model NAME is required (e.g. ptcnn-skeleton)");
  if (key.empty()) key = random_idempotency_key("rigctl-");
  if (key.size() > 128) throw std::invalid_argument("--idempotency-key is at most 128 bytes");

  ServiceClient client(conn);
  std::error_code ec;
  if (!dataset.empty() && fs::exists(dataset, ec)) {
    const v1::Artifact a = upload_dataset(client, dataset);
    if (!conn.json) std::printf("uploaded %s as %s (%llu bytes)\n", dataset.c_str(), a.id().c_str(),
                                static_cast<unsigned long long>(a.bytes()));
    spec.set_dataset_id(a.id());
  } else {
    spec.set_dataset_id(dataset);  // an artifact id, or empty: the server's default data
  }

  v1::SubmitJobRequest request;
  request.set_idempotency_key(key);
  *request.mutable_spec()->mutable_train() = spec;
  const v1::SubmitJobResponse response = submit_job(client, request);
  if (conn.json) {
    std::printf("%s\n", nlohmann::json{{"job_id", response.job_id()}, {"created", response.created()},
                                       {"idempotency_key", key}}.dump().c_str());
  } else {
    std::printf("job %s %s (idempotency key %s)\n", response.job_id().c_str(),
                response.created() ? "submitted" : "already existed", key.c_str());
  }
  std::fflush(stdout);
  if (detach) return exit_code::kOk;
  return follow_job(client, response.job_id(), 0, conn.json);
}

int run_watch(const std::vector<std::string>& raw) {
  std::vector<std::string> args = raw;
  const ConnectionOptions conn = take_connection_options(args);
  std::string job;
  std::uint64_t after = 0;
  for (std::size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--after" && i + 1 < args.size()) after = parse_uint_option("--after", args[++i], ~std::uint64_t{0});
    else if (!args[i].empty() && args[i][0] == '-') throw std::invalid_argument("unknown option " + args[i]);
    else if (job.empty()) job = args[i];
    else throw std::invalid_argument("one JOB, got a second: " + args[i]);
  }
  if (job.empty()) throw std::invalid_argument("JOB is required");
  ServiceClient client(conn);
  return follow_job(client, job, after, conn.json);
}

int run_jobs(const std::vector<std::string>& raw) {
  std::vector<std::string> args = raw;
  const ConnectionOptions conn = take_connection_options(args);
  v1::ListJobsRequest request;
  std::string job;
  bool all = false;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a == "--state" && i + 1 < args.size()) {
      v1::JobState s;
      if (!parse_state(args[++i], &s))
        throw std::invalid_argument("--state wants queued, running, succeeded, failed or cancelled");
      request.set_state(s);
    } else if (a == "--limit" && i + 1 < args.size()) {
      request.set_limit(static_cast<std::uint32_t>(parse_uint_option(a, args[++i], 1000)));
    } else if (a == "--all") all = true;
    else if (!a.empty() && a[0] == '-') throw std::invalid_argument("unknown option " + a);
    else if (job.empty()) job = a;
    else throw std::invalid_argument("one JOB, got a second: " + a);
  }
  ServiceClient client(conn);
  if (!job.empty()) {
    v1::GetJobRequest get;
    get.set_job_id(job);
    v1::Job j;
    auto ctx = client.context();
    client.check(client.stub().GetJob(ctx.get(), get, &j), "GetJob " + job);
    if (conn.json) {
      std::printf("%s\n", to_json_line(j).c_str());
      return exit_code::kOk;
    }
    std::printf("job %s  %s  %s  attempt %d/%d  model %s\n", j.id().c_str(), state_name(j.state()).c_str(),
                v1::JobKind_Name(j.kind()).c_str(), j.attempt(), j.max_attempts(), job_model(j).c_str());
    std::printf("  created %s  updated %s  key %s  last event %llu\n", when(j.created_unix_ms()).c_str(),
                when(j.updated_unix_ms()).c_str(), j.idempotency_key().c_str(),
                static_cast<unsigned long long>(j.last_sequence()));
    std::printf("  progress epoch %lld/%lld step %lld/%lld\n", static_cast<long long>(j.progress().epoch()),
                static_cast<long long>(j.progress().epochs()), static_cast<long long>(j.progress().step()),
                static_cast<long long>(j.progress().steps()));
    for (const auto& [k, v] : j.progress().metrics()) std::printf("    %s = %.6g\n", k.c_str(), v);
    if (!j.error().empty()) std::printf("  error: %s\n", j.error().c_str());
    for (const auto& a : j.artifacts())
      std::printf("  artifact %s %s %s (%llu bytes)\n", a.kind().c_str(), a.id().c_str(), a.name().c_str(),
                  static_cast<unsigned long long>(a.bytes()));
    return exit_code::kOk;
  }
  // The table shows no spec beyond the model, nor artifacts; --json prints the jobs whole.
  if (!conn.json) request.set_view(v1::JOB_VIEW_SUMMARY);
  std::vector<v1::Job> jobs;
  for (;;) {
    v1::ListJobsResponse response;
    auto ctx = client.context();
    client.check(client.stub().ListJobs(ctx.get(), request, &response), "ListJobs");
    jobs.insert(jobs.end(), response.jobs().begin(), response.jobs().end());
    if (!all || response.next_page_token().empty()) break;
    request.set_page_token(response.next_page_token());
  }
  if (conn.json) {
    std::string line = "[";
    for (std::size_t i = 0; i < jobs.size(); ++i) line += (i ? "," : "") + to_json_line(jobs[i]);
    std::printf("%s]\n", line.c_str());
    return exit_code::kOk;
  }
  std::printf("%-36s %-10s %-7s %-12s %-22s %s\n", "ID", "STATE", "ATTEMPT", "EPOCH", "MODEL", "UPDATED (UTC)");
  for (const auto& j : jobs) {
    const std::string epoch = std::to_string(j.progress().epoch()) + "/" + std::to_string(j.progress().epochs());
    std::printf("%-36s %-10s %-7d %-12s %-22s %s\n", j.id().c_str(), state_name(j.state()).c_str(), j.attempt(),
                epoch.c_str(), job_model(j).c_str(), when(j.updated_unix_ms()).c_str());
  }
  return exit_code::kOk;
}

int run_cancel(const std::vector<std::string>& raw) {
  std::vector<std::string> args = raw;
  const ConnectionOptions conn = take_connection_options(args);
  if (args.size() != 1 || args[0].empty() || args[0][0] == '-') throw std::invalid_argument("usage: cancel JOB");
  ServiceClient client(conn);
  v1::CancelJobRequest request;
  request.set_job_id(args[0]);
  v1::Job job;
  auto ctx = client.context();
  client.check(client.stub().CancelJob(ctx.get(), request, &job), "CancelJob " + args[0]);
  if (conn.json) std::printf("%s\n", to_json_line(job).c_str());
  else std::printf("job %s %s\n", job.id().c_str(), state_name(job.state()).c_str());
  return exit_code::kOk;
}

int run_delete(const std::vector<std::string>& raw) {
  std::vector<std::string> args = raw;
  const ConnectionOptions conn = take_connection_options(args);
  if (args.size() != 1 || args[0].empty() || args[0][0] == '-') throw std::invalid_argument("usage: delete JOB");
  ServiceClient client(conn);
  v1::DeleteJobRequest request;
  request.set_job_id(args[0]);
  v1::DeleteJobResponse response;
  auto ctx = client.context();
  client.check(client.stub().DeleteJob(ctx.get(), request, &response), "DeleteJob " + args[0]);
  if (conn.json) {
    std::printf("%s\n", to_json_line(response).c_str());
  } else {
    std::printf("job %s deleted: %d artifacts, %llu bytes", args[0].c_str(), response.deleted_artifact_ids_size(),
                static_cast<unsigned long long>(response.freed_bytes()));
    if (response.kept_artifact_ids_size() > 0)
      std::printf("; %d checkpoints kept for registered models", response.kept_artifact_ids_size());
    std::printf("\n");
  }
  return exit_code::kOk;
}

}  // namespace autorig::client
