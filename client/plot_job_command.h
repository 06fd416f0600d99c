// `rigctl plot JOB -o PNG [--width W]`: the training curves of a job on rig-server.  The
// job's "log" artifact (its metrics.jsonl) is downloaded when it has one; otherwise the log
// is rebuilt from the job's metric events (WatchJob), in core/train/train_log.h's format.
// Either way the picture is client/plot_command.h's.  `rigctl plot LOG.jsonl -o PNG` (an
// existing local file) plots that file directly.
#pragma once

#include "autorig/v1/rig_service.pb.h"

#include <string>
#include <vector>

namespace autorig::client {

// metrics.jsonl lines (core/train/train_log.h) for a job's metric events: scope "step" →
// {"event":"step",…,"values"}, "epoch" → {"event":"epoch",…,"train"}, "validation" →
// {"event":"epoch",…,"validation"}.  Other events are left out.
std::string metrics_log_from_events(const std::vector<autorig::v1::JobEvent>& events);

int run_plot_job(const std::vector<std::string>& args);

}  // namespace autorig::client
