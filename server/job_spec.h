// Checks a SubmitJob request before it is stored: idempotency key, spec kind, model name,
// dataset artifact, hyperparameters and the trainer's config JSON (core/train's
// parse_train_config: unknown keys and bad values are InvalidArgument naming the key).
// A batch_predict spec has its models pinned: empty model ids become the pair serving now,
// and both ids are checked (unknown → NotFound, wrong kind → InvalidArgument), so the
// stored spec names the models the job will run whatever SetServingModel does later.
#pragma once

#include "server/job_store.h"
#include "server/model_catalog.h"

#include <absl/status/status.h>

namespace autorig::server {

// The spec to store, or why the request is refused.
absl::StatusOr<autorig::v1::JobSpec> validate_submit(const autorig::v1::SubmitJobRequest& request, JobStore& store,
                                                     const ModelCatalog& catalog);

}  // namespace autorig::server
