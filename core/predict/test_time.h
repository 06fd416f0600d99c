// The test-time averages around a skeleton and a skin model, composed one way wherever they
// are used (the Rigger, rigctl evaluate, the trainer's validation): the mirror's wrapper
// around the model (mirror_average.h), the clouds' around that (cloud_ensemble.h).
// Inference only; the models are not owned and either may be null.
#pragma once

#include "core/models/model.h"

#include <memory>

namespace autorig::predict {

inline constexpr int kMaxClouds = 64;  // a batch of B meshes is B·K clouds

struct TestTimeOptions {
  bool mirror_average = false;
  int clouds = 1;  // 1..kMaxClouds
};

class TestTimeModels {
 public:
  TestTimeModels() = default;
  // Throws std::invalid_argument for clouds outside [1, kMaxClouds].
  TestTimeModels(models::SkeletonModel<float>* skeleton, models::SkinModel<float>* skin, TestTimeOptions options);

  // The outermost wrapper of each model (the model itself with no average; null without it).
  models::SkeletonModel<float>* skeleton() const { return skeleton_; }
  models::SkinModel<float>* skin() const { return skin_; }

 private:
  std::unique_ptr<models::SkeletonModel<float>> mirrored_skeleton_, ensemble_skeleton_;
  std::unique_ptr<models::SkinModel<float>> mirrored_skin_, ensemble_skin_;
  models::SkeletonModel<float>* skeleton_ = nullptr;
  models::SkinModel<float>* skin_ = nullptr;
};

}  // namespace autorig::predict
