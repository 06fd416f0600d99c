#include "proto/convert/predict_options.h"

#include "core/rig/skeleton.h"

#include <absl/strings/str_cat.h>

#include <string>

namespace autorig::convert {

absl::Status check_predict_options(const autorig::v1::PredictOptions& options, std::string_view field) {
  namespace v1 = autorig::v1;
  const auto bad = [&](std::string_view option, const std::string& problem) {
    return absl::InvalidArgumentError(absl::StrCat(std::string(field), ".", std::string(option), ": ", problem));
  };
  if (options.skin_top_k() > static_cast<unsigned>(rig::kNumJoints))
    return bad("skin_top_k", absl::StrCat(options.skin_top_k(), " is above ", rig::kNumJoints));
  if (options.glb_influences() != 0 && options.glb_influences() != 4 && options.glb_influences() != 8)
    return bad("glb_influences", absl::StrCat(options.glb_influences(), " is not 4 or 8"));
  if (!v1::JointNaming_IsValid(options.naming()))
    return bad("naming", absl::StrCat("unknown value ", static_cast<int>(options.naming())));
  if (!v1::OutputFormat_IsValid(options.output_format()))
    return bad("output_format", absl::StrCat("unknown value ", static_cast<int>(options.output_format())));
  return absl::OkStatus();
}

int glb_influences_of(const autorig::v1::PredictOptions& options) {
  return options.glb_influences() == 0 ? 4 : static_cast<int>(options.glb_influences());
}

int skin_top_k_of(const autorig::v1::PredictOptions& options) {
  return options.skin_top_k() == 0 ? 4 : static_cast<int>(options.skin_top_k());
}

}  // namespace autorig::convert
