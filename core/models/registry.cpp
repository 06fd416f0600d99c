#include "core/models/model.h"
#include "core/models/pct_baseline.h"
#include "core/models/ptcnn.h"
#include "core/models/ptcnn_vote.h"

#include <stdexcept>

namespace autorig::models {
namespace {

[[noreturn]] void unknown(const std::string& name) {
  std::string known;
  for (const auto& n : model_names()) known += (known.empty() ? "" : ", ") + n;
  throw std::invalid_argument("unknown model \"" + name + "\" (known: " + known + ")");
}

}  // namespace

const std::vector<std::string>& model_names() {
  static const std::vector<std::string> names = {"pct-baseline-skeleton", "pct-baseline-skin",
                                                 "ptcnn-skeleton", "ptcnn-noattn-skeleton",
                                                 "ptcnn-vote-skeleton", "ptcnn-refine-skeleton", "ptcnn-skin",
                                                 "ptcnn-bone-skin"};
  return names;
}

ModelKind model_kind(const std::string& name) {
  if (name == "pct-baseline-skin" || name == "ptcnn-skin" || name == "ptcnn-bone-skin") return ModelKind::kSkin;
  if (name == "pct-baseline-skeleton" || name == "ptcnn-skeleton" || name == "ptcnn-noattn-skeleton" ||
      name == "ptcnn-vote-skeleton" || name == "ptcnn-refine-skeleton")
    return ModelKind::kSkeleton;
  unknown(name);
}

template <class T>
std::unique_ptr<SkeletonModel<T>> make_skeleton_model(const ModelConfig& c) {
  if (c.model == "pct-baseline-skeleton") return std::make_unique<PctBaselineSkeleton<T>>(c);
  if (c.model == "ptcnn-skeleton") return std::make_unique<PtcnnSkeleton<T>>(c);
  if (c.model == "ptcnn-noattn-skeleton") return std::make_unique<PtcnnNoAttnSkeleton<T>>(c);
  if (c.model == "ptcnn-vote-skeleton") return std::make_unique<PtcnnVoteSkeleton<T>>(c);
  if (c.model == "ptcnn-refine-skeleton") return std::make_unique<PtcnnVoteSkeleton<T>>(c, /*refine=*/true);
  if (model_kind(c.model) == ModelKind::kSkin)
    throw std::invalid_argument("model \"" + c.model + "\" is a skin model, not a skeleton model");
  unknown(c.model);
}

template <class T>
std::unique_ptr<SkinModel<T>> make_skin_model(const ModelConfig& c) {
  if (c.model == "pct-baseline-skin") return std::make_unique<PctBaselineSkin<T>>(c);
  if (c.model == "ptcnn-skin") return std::make_unique<PtcnnSkin<T>>(c);
  if (c.model == "ptcnn-bone-skin") return std::make_unique<PtcnnSkin<T>>(c, /*bone_prior=*/true);
  if (model_kind(c.model) == ModelKind::kSkeleton)
    throw std::invalid_argument("model \"" + c.model + "\" is a skeleton model, not a skin model");
  unknown(c.model);
}

template std::unique_ptr<SkeletonModel<float>> make_skeleton_model<float>(const ModelConfig&);
template std::unique_ptr<SkeletonModel<double>> make_skeleton_model<double>(const ModelConfig&);
template std::unique_ptr<SkinModel<float>> make_skin_model<float>(const ModelConfig&);
template std::unique_ptr<SkinModel<double>> make_skin_model<double>(const ModelConfig&);

}  // namespace autorig::models
