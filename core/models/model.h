// The two kinds of rigging network and the registry that builds them by name.
//
//   SkeletonModel:  points 3×(B·N)                       → joints 3×(B·J)
//   SkinModel:      points 3×(B·N), joints 3×(B·J)       → skin weights J×(B·N)
//
// (layouts: core/nn/tensor.h).  Every model owns its ParamStore; backward() accumulates
// into params().grads() and must follow a forward() in Mode::kTrain or kInfer on the same
// inputs (which the caller keeps alive and unchanged in between).
#pragma once

#include "core/models/model_config.h"
#include "core/nn/param_store.h"
#include "core/nn/rng.h"
#include "core/nn/tensor.h"

#include <memory>
#include <string>
#include <vector>

namespace autorig::models {

using nn::Index;
using nn::Mat;
using nn::Mode;

enum class ModelKind { kSkeleton, kSkin };

template <class T>
class Model {
 public:
  virtual ~Model() = default;
  nn::ParamStore<T>& params() { return params_; }
  const nn::ParamStore<T>& params() const { return params_; }
  const ModelConfig& config() const { return config_; }
  // The generator of the dropout masks (nullptr: the model draws none).  The trainer
  // reseeds it every step, so a resumed run draws the same masks.
  virtual nn::Rng* dropout_rng() { return nullptr; }

 protected:
  explicit Model(ModelConfig config) : config_(std::move(config)) {}
  nn::ParamStore<T> params_;
  ModelConfig config_;
};

template <class T>
class SkeletonModel : public Model<T> {
 public:
  // points: 3 × (B·N) → returns joints 3 × (B·J), owned by the model until the next call.
  virtual const Mat<T>& forward(const Mat<T>& points, Index batch, Mode mode) = 0;
  // djoints: 3 × (B·J).
  virtual void backward(const Mat<T>& djoints) = 0;

 protected:
  using Model<T>::Model;
};

template <class T>
class SkinModel : public Model<T> {
 public:
  // points: 3 × (B·N), joints: 3 × (B·J) → skin weights J × (B·N), each column sums to 1.
  virtual const Mat<T>& forward(const Mat<T>& points, const Mat<T>& joints, Index batch,
                                Mode mode) = 0;
  // dskin: J × (B·N) → returns d(loss)/d(joints), 3 × (B·J) (for end-to-end training).
  virtual const Mat<T>& backward(const Mat<T>& dskin) = 0;

 protected:
  using Model<T>::Model;
};

// Registered names: pct-baseline-skeleton, pct-baseline-skin, ptcnn-skeleton,
// ptcnn-noattn-skeleton, ptcnn-vote-skeleton, ptcnn-refine-skeleton, ptcnn-skin,
// ptcnn-bone-skin.  Unknown names throw std::invalid_argument
// listing the known ones.
const std::vector<std::string>& model_names();

// The pair rig-server serves unless SetServingModel says otherwise (docs/model-card.md);
// models/<name>.ckpt holds their trained parameters.
inline constexpr const char* kServedSkeletonModel = "ptcnn-refine-skeleton";
inline constexpr const char* kServedSkinModel = "ptcnn-bone-skin";
ModelKind model_kind(const std::string& name);

// Builds the model named config.model, parameters initialized from config.seed.
template <class T>
std::unique_ptr<SkeletonModel<T>> make_skeleton_model(const ModelConfig& config);
template <class T>
std::unique_ptr<SkinModel<T>> make_skin_model(const ModelConfig& config);

}  // namespace autorig::models
