#include "client/job_watch.h"

#include <google/protobuf/util/json_util.h>
#include <spdlog/spdlog.h>

#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <thread>

namespace autorig::client {
namespace {

namespace v1 = autorig::v1;
using Clock = std::chrono::steady_clock;

bool retryable(grpc::StatusCode code) {
  switch (code) {
    case grpc::StatusCode::UNAVAILABLE:
    case grpc::StatusCode::INTERNAL:  // a reset stream
    case grpc::StatusCode::UNKNOWN:
    case grpc::StatusCode::ABORTED:
    case grpc::StatusCode::CANCELLED:  // the server cancelled streams while shutting down
    case grpc::StatusCode::DEADLINE_EXCEEDED: return true;
    default: return false;
  }
}

std::string metrics_text(const google::protobuf::Map<std::string, double>& values) {
  std::vector<std::pair<std::string, double>> sorted(values.begin(), values.end());
  std::sort(sorted.begin(), sorted.end());
  std::string s;
  char buf[96];
  for (const auto& [k, v] : sorted) {
    std::snprintf(buf, sizeof buf, "%s%s=%.4g", s.empty() ? "" : " ", k.c_str(), v);
    s += buf;
  }
  return s;
}

}  // namespace

std::string state_name(v1::JobState state) {
  std::string n = v1::JobState_Name(state);
  if (n.rfind("JOB_STATE_", 0) == 0) n = n.substr(10);
  std::transform(n.begin(), n.end(), n.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return n;
}

bool parse_state(const std::string& name, v1::JobState* state) {
  std::string upper = "JOB_STATE_" + name;
  std::transform(upper.begin(), upper.end(), upper.begin(), [](unsigned char c) { return static_cast<char>(std::toupper(c)); });
  return v1::JobState_Parse(upper, state) && *state != v1::JOB_STATE_UNSPECIFIED;
}

bool terminal(v1::JobState s) {
  return s == v1::JOB_STATE_SUCCEEDED || s == v1::JOB_STATE_FAILED || s == v1::JOB_STATE_CANCELLED;
}

std::string to_json_line(const google::protobuf::Message& message) {
  std::string out;
  google::protobuf::util::JsonPrintOptions o;
  o.preserve_proto_field_names = true;
  (void)google::protobuf::util::MessageToJsonString(message, &out, o);
  return out;
}

WatchOutcome watch_job(ServiceClient& client, const std::string& job_id, const WatchOptions& options,
                       const std::function<void(const v1::JobEvent&)>& on_event) {
  WatchOutcome out;
  out.last_sequence = options.after_sequence;
  auto failing_since = Clock::now();
  double backoff = 0.1;
  for (;;) {
    v1::WatchJobRequest request;
    request.set_job_id(job_id);
    request.set_after_sequence(out.last_sequence);
    auto ctx = client.context(0);  // a stream: no deadline
    auto reader = client.stub().WatchJob(ctx.get(), request);
    v1::JobEvent event;
    while (reader->Read(&event)) {
      if (event.sequence() <= out.last_sequence) continue;  // already delivered (never, by contract)
      if (event.sequence() != out.last_sequence + 1) {
        out.gaps += event.sequence() - out.last_sequence - 1;
        spdlog::warn("event=watch_gap job={} after={} got={}", job_id, out.last_sequence, event.sequence());
      }
      out.last_sequence = event.sequence();
      failing_since = Clock::now();
      backoff = 0.1;
      on_event(event);
    }
    const grpc::Status status = reader->Finish();
    if (status.ok()) {
      // The stream ends when the job does; make sure it did (a draining server may close it).
      v1::GetJobRequest get;
      get.set_job_id(job_id);
      auto gctx = client.context();
      const grpc::Status gs = client.stub().GetJob(gctx.get(), get, &out.job);
      if (gs.ok() && terminal(out.job.state()) && out.job.last_sequence() <= out.last_sequence) return out;
      if (!gs.ok() && !retryable(gs.error_code())) client.check(gs, "GetJob " + job_id);
    } else if (!retryable(status.error_code())) {
      client.check(status, "WatchJob " + job_id);
    }
    const double failing = std::chrono::duration<double>(Clock::now() - failing_since).count();
    if (failing > options.reconnect_for_seconds)
      client.check(status.ok() ? grpc::Status(grpc::StatusCode::UNAVAILABLE, "the stream keeps ending before the job")
                               : status,
                   "WatchJob " + job_id + " (gave up reconnecting after " +
                       std::to_string(static_cast<int>(failing)) + " s)");
    spdlog::info("event=watch_reconnect job={} after_sequence={} code={} in_seconds={:.1f}", job_id,
                 out.last_sequence, status_code_name(status.error_code()), backoff);
    std::this_thread::sleep_for(std::chrono::milliseconds(static_cast<int>(backoff * 1000)));
    backoff = std::min(backoff * 2, 5.0);
    ++out.reconnects;
  }
}

ProgressView::ProgressView(const v1::Job& job)
    : epochs_(job.progress().epochs()), steps_(job.progress().steps()), tty_(::isatty(2) == 1) {
  if (job.spec().has_train() && epochs_ == 0) epochs_ = job.spec().train().epochs();
}

void ProgressView::clear_bar() {
  if (bar_shown_) {
    std::fputs("\r\033[K", stderr);
    bar_shown_ = false;
  }
}

void ProgressView::draw_bar(std::int64_t epoch, std::int64_t step,
                            const google::protobuf::Map<std::string, double>& values) {
  if (!tty_) return;
  const double frac = steps_ > 0 ? static_cast<double>(step) / static_cast<double>(steps_)
                      : epochs_ > 0 ? static_cast<double>(epoch) / static_cast<double>(epochs_) : 0.0;
  constexpr int kWidth = 24;
  const int filled = std::clamp(static_cast<int>(frac * kWidth + 0.5), 0, kWidth);
  std::string bar(static_cast<std::size_t>(filled), '#');
  bar.append(static_cast<std::size_t>(kWidth - filled), '-');
  // A batch-prediction job has no epochs: its steps are meshes.
  std::string line = "[" + bar + "] " +
                     (epochs_ > 0 ? "epoch " + std::to_string(epoch) + "/" + std::to_string(epochs_) + " step " : "mesh ") +
                     std::to_string(step) + (steps_ > 0 ? "/" + std::to_string(steps_) : "") + " " + metrics_text(values);
  if (line.size() > 160) line.resize(160);
  std::fprintf(stderr, "\r\033[K%s", line.c_str());
  std::fflush(stderr);
  bar_shown_ = true;
}

void ProgressView::on_event(const v1::JobEvent& e) {
  switch (e.kind_case()) {
    case v1::JobEvent::kMetrics: {
      const auto& m = e.metrics();
      if (m.scope() == "step") {
        if (m.values().count("steps")) steps_ = static_cast<std::int64_t>(m.values().at("steps"));
        draw_bar(m.epoch(), m.step(), m.values());
        return;
      }
      clear_bar();
      std::printf("[%llu] %s metrics (epoch %lld of %lld, step %lld): %s\n", static_cast<unsigned long long>(e.sequence()),
                  m.scope().c_str(), static_cast<long long>(m.epoch()), static_cast<long long>(epochs_),
                  static_cast<long long>(m.step()), metrics_text(m.values()).c_str());
      break;
    }
    case v1::JobEvent::kState:
      clear_bar();
      std::printf("[%llu] state %s (attempt %d)%s%s\n", static_cast<unsigned long long>(e.sequence()),
                  state_name(e.state().state()).c_str(), e.state().attempt(), e.state().message().empty() ? "" : ": ",
                  e.state().message().c_str());
      break;
    case v1::JobEvent::kCheckpoint: {
      clear_bar();
      const auto& c = e.checkpoint();
      std::printf("[%llu] checkpoint %s epoch %lld step %lld%s %s\n", static_cast<unsigned long long>(e.sequence()),
                  c.artifact().id().c_str(), static_cast<long long>(c.epoch()), static_cast<long long>(c.step()),
                  c.best() ? " (best)" : "", metrics_text(c.metrics()).c_str());
      break;
    }
    case v1::JobEvent::kResult: {
      clear_bar();
      std::string ids;
      for (const auto& a : e.result().artifacts()) ids += " " + a.kind() + ":" + a.id();
      std::printf("[%llu] result%s%s%s\n", static_cast<unsigned long long>(e.sequence()), ids.c_str(),
                  e.result().model_id().empty() ? "" : " model ", e.result().model_id().c_str());
      break;
    }
    case v1::JobEvent::kLog:
      clear_bar();
      std::printf("[%llu] %s\n", static_cast<unsigned long long>(e.sequence()), e.log().c_str());
      break;
    default: break;
  }
  std::fflush(stdout);
}

void ProgressView::finish() {
  if (bar_shown_) {
    std::fputc('\n', stderr);
    bar_shown_ = false;
  }
}

}  // namespace autorig::client
