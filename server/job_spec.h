// Checks a SubmitJob request before it is stored: idempotency key, spec kind, model name,
// dataset artifact, hyperparameters and the trainer's config JSON (core/train's
// parse_train_config: unknown keys and bad values are InvalidArgument naming the key).
#pragma once

#include "server/job_store.h"

#include <absl/status/status.h>

namespace autorig::server {

absl::Status validate_submit(const autorig::v1::SubmitJobRequest& request, JobStore& store);

}  // namespace autorig::server
