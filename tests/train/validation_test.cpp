// The validation's optional outputs (core/train/validation.h): per-joint errors, and the
// predicted joints re-centred on each sample's mesh, on coarse synthetic characters.
#include "core/train/validation.h"

#include "core/train/dataset.h"
#include "tests/train/tiny_config.h"

#include <gtest/gtest.h>

#include <string>
#include <utility>
#include <vector>

namespace autorig::train {
namespace {

using nn::Index;
constexpr Index J = rig::kNumJoints;

nn::Mat<float> centroid(const nn::Mat<float>& points) { return points.rowwise().mean(); }

// Every sample's joints: the cloud's centroid + a fixed offset per joint (3 × J).
class CentroidPlusOffset final : public models::SkeletonModel<float> {
 public:
  explicit CentroidPlusOffset(nn::Mat<float> offsets) : SkeletonModel<float>(models::ModelConfig{}), offsets_(std::move(offsets)) {}
  const nn::Mat<float>& forward(const nn::Mat<float>& points, Index batch, nn::Mode) override {
    const Index n = points.cols() / batch;
    out_.resize(3, batch * J);
    for (Index b = 0; b < batch; ++b)
      out_.middleCols(b * J, J) = offsets_.colwise() + centroid(points.middleCols(b * n, n)).col(0);
    return out_;
  }
  void backward(const nn::Mat<float>&) override {}
  nn::Mat<float> offsets_, out_;
};

struct Fixture {
  TrainConfig config = testing::tiny_config();
  Dataset data;
  Fixture() {
    auto d = load_dataset(config.data, nullptr);
    EXPECT_TRUE(d.ok()) << d.status();
    if (d.ok()) data = *std::move(d);
  }
};

// The samples' mean skeleton about their clouds' centroids, the hands moved 0.02 off it:
// joints inside the body, not on the true ones.
nn::Mat<float> mean_offsets(const std::vector<Sample>& samples) {
  nn::Mat<float> o = nn::Mat<float>::Zero(3, J);
  for (const Sample& s : samples) o += s.joints.colwise() - centroid(s.points).col(0);
  o /= static_cast<float>(samples.size());
  for (int j : {rig::kLHand, rig::kRHand}) o(1, j) += 0.02f, o(2, j) += 0.02f;
  return o;
}

std::string joint_key(int j) { return "joint_error." + std::string(rig::kJointNames[static_cast<std::size_t>(j)]); }

TEST(Validation, PerJointErrorsAreHalfTheDistanceToEachTrueJoint) {
  Fixture f;
  f.config.validation.per_joint_errors = true;
  const auto samples = make_validation_samples(f.data.validation, f.config);
  ASSERT_FALSE(samples.empty());
  EXPECT_EQ(samples[0].surface_vertices.cols(), 0) << "no surface kept unless centring asks for it";
  CentroidPlusOffset model(mean_offsets(samples));
  SingleProcessCommunicator comm;
  const auto m = validate(samples, {&model, nullptr, nullptr}, TrainMode::kSkeleton, f.config.validation, comm);
  for (int j = 0; j < J; ++j) {
    double want = 0;
    for (const Sample& s : samples)
      want += 0.5 * (model.forward(s.points, 1, nn::Mode::kInfer).col(j) - s.joints.col(j)).norm();
    ASSERT_TRUE(m.contains(joint_key(j)));
    EXPECT_NEAR(m.at(joint_key(j)), want / static_cast<double>(samples.size()), 1e-5) << joint_key(j);
  }
  f.config.validation.per_joint_errors = false;
  EXPECT_FALSE(validate(samples, {&model, nullptr, nullptr}, TrainMode::kSkeleton, f.config.validation, comm)
                   .contains(joint_key(0)));
}

TEST(Validation, SectionCentringMovesOnlyTheNamedJoints) {
  Fixture f;
  f.config.validation.per_joint_errors = true;
  const auto plain_samples = make_validation_samples(f.data.validation, f.config);
  ASSERT_FALSE(plain_samples.empty());
  CentroidPlusOffset model(mean_offsets(plain_samples));
  SingleProcessCommunicator comm;
  const auto plain = validate(plain_samples, {&model, nullptr, nullptr}, TrainMode::kSkeleton, f.config.validation, comm);
  f.config.validation.section_centring.joints = {rig::kLHand, rig::kRHand};
  const auto samples = make_validation_samples(f.data.validation, f.config);
  EXPECT_EQ(samples[0].surface_vertices.cols(), f.data.validation[0].vertices.cols());
  EXPECT_EQ(samples[0].surface_faces.cols(), f.data.validation[0].faces.cols());
  const auto centred = validate(samples, {&model, nullptr, nullptr}, TrainMode::kSkeleton, f.config.validation, comm);
  for (int j = 0; j < J; ++j) {
    if (j == rig::kLHand || j == rig::kRHand) continue;
    EXPECT_DOUBLE_EQ(centred.at(joint_key(j)), plain.at(joint_key(j))) << joint_key(j);
  }
  for (int j : {rig::kLHand, rig::kRHand})
    EXPECT_NE(centred.at(joint_key(j)), plain.at(joint_key(j))) << joint_key(j) << " was not moved";
}

}  // namespace
}  // namespace autorig::train
