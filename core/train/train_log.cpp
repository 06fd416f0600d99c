#include "core/train/train_log.h"

#include <absl/status/status.h>

#include <cmath>
#include <unistd.h>

namespace autorig::train {
namespace {

// Non-finite numbers are not JSON: null instead.
nlohmann::json values_json(const std::map<std::string, double>& values) {
  nlohmann::json j = nlohmann::json::object();
  for (const auto& [k, v] : values) j[k] = std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
  return j;
}

std::string host_name() {
  char buf[256] = {};
  if (gethostname(buf, sizeof(buf) - 1) != 0) return "localhost";
  return buf;
}

}  // namespace

absl::StatusOr<std::unique_ptr<TrainLog>> TrainLog::open(const std::string& dir, bool tensorboard,
                                                         std::function<double()> now, TrainObserver* next) {
  std::unique_ptr<TrainLog> log(new TrainLog());
  log->now_ = std::move(now);
  log->next_ = next;
  const std::string path = dir + "/metrics.jsonl";
  log->jsonl_.open(path, std::ios::app);
  if (!log->jsonl_) return absl::PermissionDeniedError("train log: cannot open " + path);
  if (tensorboard) {
    auto w = TfEventWriter::open(dir, log->now_(), host_name());
    if (!w.ok()) return w.status();
    log->events_.emplace(std::move(*w));
  }
  return log;
}

void TrainLog::write(const nlohmann::json& j) {
  jsonl_ << j.dump() << '\n';
  jsonl_.flush();
}

void TrainLog::on_step(const StepReport& r) {
  const double t = now_();
  write({{"event", "step"}, {"epoch", r.epoch}, {"epochs", r.epochs}, {"step", r.step},
         {"steps", r.steps}, {"time", t}, {"values", values_json(r.values)}});
  if (events_) {
    std::map<std::string, double> s;
    for (const auto& [k, v] : r.values) s["train/" + k] = v;
    events_->write_scalars(t, r.step, s);
  }
  if (next_) next_->on_step(r);
}

void TrainLog::on_epoch(const EpochReport& r) {
  const double t = now_();
  write({{"event", "epoch"}, {"epoch", r.epoch}, {"epochs", r.epochs}, {"step", r.step},
         {"seconds", r.seconds}, {"time", t}, {"train", values_json(r.train)},
         {"validation", values_json(r.validation)}});
  if (events_) {
    std::map<std::string, double> s;
    for (const auto& [k, v] : r.train) s["epoch/train/" + k] = v;
    for (const auto& [k, v] : r.validation) s["validation/" + k] = v;
    s["epoch/seconds"] = r.seconds;
    events_->write_scalars(t, r.step, s);
  }
  if (next_) next_->on_epoch(r);
}

void TrainLog::on_checkpoint(const CheckpointReport& r) {
  write({{"event", "checkpoint"}, {"path", r.path}, {"epoch", r.epoch}, {"step", r.step},
         {"best", r.best}, {"metrics", values_json(r.metrics)}});
  if (next_) next_->on_checkpoint(r);
}

void TrainLog::on_warning(const std::string& message) {
  write({{"event", "warning"}, {"message", message}});
  if (next_) next_->on_warning(message);
}

}  // namespace autorig::train
