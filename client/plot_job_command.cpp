#include "client/plot_job_command.h"

#include "client/artifact_commands.h"
#include "client/job_watch.h"
#include "client/plot_command.h"
#include "client/service_client.h"

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>

namespace autorig::client {
namespace {

namespace fs = std::filesystem;
namespace v1 = autorig::v1;

nlohmann::json values_of(const google::protobuf::Map<std::string, double>& m) {
  nlohmann::json j = nlohmann::json::object();
  for (const auto& [k, v] : m) j[k] = v;
  return j;
}

}  // namespace

std::string metrics_log_from_events(const std::vector<v1::JobEvent>& events) {
  std::string out;
  for (const auto& e : events) {
    if (!e.has_metrics()) continue;
    const auto& m = e.metrics();
    nlohmann::json line = {{"epoch", m.epoch()}, {"step", m.step()}, {"time", static_cast<double>(e.time_unix_ms()) / 1000}};
    if (m.scope() == "step") {
      line["event"] = "step";
      line["values"] = values_of(m.values());
    } else if (m.scope() == "epoch") {
      line["event"] = "epoch";
      line["train"] = values_of(m.values());
    } else if (m.scope() == "validation") {
      line["event"] = "epoch";
      line["validation"] = values_of(m.values());
    } else {
      continue;
    }
    out += line.dump() + "\n";
  }
  return out;
}

int run_plot_job(const std::vector<std::string>& raw) {
  // A local log file: H1's command as it is.
  for (const auto& a : raw) {
    if (a.empty() || a[0] == '-') continue;
    std::error_code ec;
    if (fs::is_regular_file(a, ec)) return run_plot(raw);
    break;
  }
  std::vector<std::string> args = raw;
  const ConnectionOptions conn = take_connection_options(args);
  std::string job;
  std::vector<std::string> rest;  // -o PNG, --width W: passed on
  for (std::size_t i = 0; i < args.size(); ++i) {
    if (!args[i].empty() && args[i][0] == '-') {
      rest.push_back(args[i]);
      if (i + 1 < args.size()) rest.push_back(args[++i]);
    } else if (job.empty()) {
      job = args[i];
    } else {
      throw std::invalid_argument("one JOB (or LOG.jsonl), got a second: " + args[i]);
    }
  }
  if (job.empty()) throw std::invalid_argument("usage: plot JOB|LOG.jsonl -o PNG");
  ServiceClient client(conn);
  v1::GetJobRequest get;
  get.set_job_id(job);
  v1::Job j;
  {
    auto ctx = client.context();
    client.check(client.stub().GetJob(ctx.get(), get, &j), "GetJob " + job);
  }
  const fs::path tmp = fs::temp_directory_path() / ("rigctl-plot-" + std::to_string(::getpid()) + ".jsonl");
  std::string source;
  for (const auto& a : j.artifacts())
    if (a.kind() == "log") {
      download_artifact(client, a.id(), tmp.string(), false);
      source = "artifact " + a.id();
      break;
    }
  if (source.empty()) {
    // No log artifact: rebuild it from the events (all of them, up to now).
    std::vector<v1::JobEvent> events;
    v1::WatchJobRequest w;
    w.set_job_id(job);
    auto ctx = client.context(0);
    if (!terminal(j.state())) ctx->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
    auto reader = client.stub().WatchJob(ctx.get(), w);
    v1::JobEvent e;
    while (reader->Read(&e)) {
      events.push_back(e);
      if (e.sequence() >= j.last_sequence()) {
        ctx->TryCancel();
        break;
      }
    }
    const grpc::Status st = reader->Finish();
    if (!st.ok() && st.error_code() != grpc::StatusCode::CANCELLED && st.error_code() != grpc::StatusCode::DEADLINE_EXCEEDED)
      client.check(st, "WatchJob " + job);
    std::ofstream f(tmp);
    f << metrics_log_from_events(events);
    if (!f) throw CommandError(exit_code::kFailure, tmp.string() + ": cannot write");
    source = std::to_string(events.size()) + " events";
  }
  spdlog::info("event=plot_job job={} from=\"{}\"", job, source);
  std::vector<std::string> plot_args = {tmp.string()};
  plot_args.insert(plot_args.end(), rest.begin(), rest.end());
  const int code = run_plot(plot_args);
  std::error_code ec;
  fs::remove(tmp, ec);
  return code;
}

}  // namespace autorig::client
