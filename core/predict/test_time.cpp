#include "core/predict/test_time.h"

#include "core/predict/cloud_ensemble.h"
#include "core/predict/mirror_average.h"

#include <stdexcept>
#include <string>

namespace autorig::predict {

TestTimeModels::TestTimeModels(models::SkeletonModel<float>* skeleton, models::SkinModel<float>* skin,
                               TestTimeOptions options)
    : skeleton_(skeleton), skin_(skin) {
  if (options.clouds < 1 || options.clouds > kMaxClouds)
    throw std::invalid_argument("test-time clouds must be in [1, " + std::to_string(kMaxClouds) + "], not " +
                                std::to_string(options.clouds));
  if (options.mirror_average && skeleton_)
    skeleton_ = (mirrored_skeleton_ = std::make_unique<MirrorAveragedSkeleton<float>>(*skeleton_)).get();
  if (options.mirror_average && skin_) skin_ = (mirrored_skin_ = std::make_unique<MirrorAveragedSkin<float>>(*skin_)).get();
  if (options.clouds > 1 && skeleton_)
    skeleton_ = (ensemble_skeleton_ = std::make_unique<CloudEnsembleSkeleton<float>>(*skeleton_, options.clouds)).get();
  if (options.clouds > 1 && skin_)
    skin_ = (ensemble_skin_ = std::make_unique<CloudEnsembleSkin<float>>(*skin_, options.clouds)).get();
}

}  // namespace autorig::predict
