// Rank 0's record of a run: every report goes to DIR/metrics.jsonl (one JSON object a
// line, appended, so a resumed run continues the same log) and, as scalars, to a
// TensorBoard event file (core/train/tfevents.h), then on to the caller's observer.
//
// metrics.jsonl lines:
//   {"event":"step","epoch":E,"epochs":…,"step":S,"steps":…,"time":T,"values":{"loss":…,"lr":…,…}}
//   {"event":"epoch","epoch":E,"step":S,"seconds":…,"time":T,"train":{…},"validation":{…}}
//   {"event":"checkpoint","path":…,"epoch":E,"step":S,"best":bool,"metrics":{…}}
//   {"event":"warning","message":…}
// TensorBoard tags: train/<term> (per step), epoch/train/<term>, validation/<metric>.
#pragma once

#include "core/train/tfevents.h"
#include "core/train/trainer.h"

#include <absl/status/statusor.h>

#include <fstream>
#include <functional>
#include <memory>
#include <optional>
#include <string>

namespace autorig::train {

class TrainLog final : public TrainObserver {
 public:
  // now(): wall-clock seconds since the Unix epoch.
  static absl::StatusOr<std::unique_ptr<TrainLog>> open(const std::string& dir, bool tensorboard,
                                                        std::function<double()> now, TrainObserver* next);

  void on_step(const StepReport& r) override;
  void on_epoch(const EpochReport& r) override;
  void on_checkpoint(const CheckpointReport& r) override;
  void on_warning(const std::string& message) override;
  bool stop_requested() override { return next_ && next_->stop_requested(); }

  std::string events_path() const { return events_ ? events_->path() : std::string(); }

 private:
  TrainLog() = default;
  void write(const nlohmann::json& j);

  std::ofstream jsonl_;
  std::optional<TfEventWriter> events_;
  std::function<double()> now_;
  TrainObserver* next_ = nullptr;
};

}  // namespace autorig::train
