// The rules for PredictOptions, written once: rig-server checks a Predict's and a
// batch-prediction job's options with them at admission, and rig-worker again before it
// builds an answer (a request that passed the one passes the other).
#pragma once

#include "autorig/v1/rig_service.pb.h"

#include <absl/status/status.h>

#include <string_view>

namespace autorig::convert {

// InvalidArgument "<field>.<option>: …": skin_top_k above 22, glb_influences other than
// 0 (= 4), 4 or 8, an unknown naming or output_format.
absl::Status check_predict_options(const autorig::v1::PredictOptions& options, std::string_view field);

// The influences a rigged GLB carries per vertex: glb_influences, 0 meaning 4.
int glb_influences_of(const autorig::v1::PredictOptions& options);
// The skin weights returned per vertex: skin_top_k, 0 meaning 4.
int skin_top_k_of(const autorig::v1::PredictOptions& options);

}  // namespace autorig::convert
