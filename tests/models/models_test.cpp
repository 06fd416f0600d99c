// Registry, configuration and shape contracts of the models.
#include "core/models/model.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace autorig::models {
namespace {

TEST(Registry, KnowsEveryNameAndItsKind) {
  ASSERT_EQ(model_names().size(), 8u);
  EXPECT_EQ(model_kind("ptcnn-skin"), ModelKind::kSkin);
  EXPECT_EQ(model_kind("ptcnn-bone-skin"), ModelKind::kSkin);
  EXPECT_EQ(model_kind("ptcnn-vote-skeleton"), ModelKind::kSkeleton);
  EXPECT_EQ(model_kind("ptcnn-refine-skeleton"), ModelKind::kSkeleton);
  EXPECT_EQ(model_kind("pct-baseline-skeleton"), ModelKind::kSkeleton);
  try {
    model_kind("pointnet");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("ptcnn-noattn-skeleton"), std::string::npos);
  }
  ModelConfig c;
  c.model = "ptcnn-skin";
  EXPECT_THROW(make_skeleton_model<float>(c), std::invalid_argument);
}

TEST(ModelConfig, JsonRoundTripAndStrictKeys) {
  ModelConfig c;
  c.model = "pct-baseline-skin";
  c.fuse = 64;
  c.dropout = 0.25;
  const nlohmann::json j = c;
  const ModelConfig back = j.get<ModelConfig>();
  EXPECT_EQ(back.model, "pct-baseline-skin");
  EXPECT_EQ(back.fuse, 64);
  EXPECT_EQ(back.dropout, 0.25);
  EXPECT_THROW((nlohmann::json{{"fusee", 3}}.get<ModelConfig>()), std::invalid_argument);
  EXPECT_THROW((nlohmann::json{{"fuse", -3}}.get<ModelConfig>()), std::invalid_argument);
  EXPECT_THROW((nlohmann::json{{"fuse", "wide"}}.get<ModelConfig>()), std::invalid_argument);
  EXPECT_THROW((nlohmann::json{{"dropout", 1.0}}.get<ModelConfig>()), std::invalid_argument);
  EXPECT_EQ((nlohmann::json{{"heads", 4}}.get<ModelConfig>().fuse), 1024);  // defaults kept
}

TEST(FullSizeModels, ParameterCountsAreThoseOfTheReport) {
  // Counted from docs/models.md by hand for the default widths.
  ModelConfig c;
  c.model = "pct-baseline-skeleton";
  const auto baseline = make_skeleton_model<float>(c);
  // conv1 384 + conv2 16384 + 2 BN 512 + 4 SA × (384 + 2·4096 + 2·16512 + 256) + conv_fuse 524288 + BN 2048
  // + linear1 524288 + bn6 1024 + linear2 131328 + bn7 512 + linear3 65792
  // + mlp.0 131584 + mlp.1 1024 + mlp.3 33858
  EXPECT_EQ(baseline->params().size(), 384 + 16384 + 512 + 4 * 41856 + 524288 + 2048 + 524288 +
                                           1024 + 131328 + 512 + 65792 + 131584 + 1024 + 33858);
}

TEST(FullSizeModels, SameSeedSameParametersAndOutputs) {
  ModelConfig c;
  c.model = "ptcnn-skeleton";
  c.npoint1 = 64;
  c.npoint2 = 32;
  c.nsample = 8;
  auto a = make_skeleton_model<float>(c);
  auto b = make_skeleton_model<float>(c);
  ASSERT_EQ(a->params().size(), b->params().size());
  EXPECT_TRUE(std::equal(a->params().values(), a->params().values() + a->params().size(),
                         b->params().values()));
  const Mat<float> points = Mat<float>::Random(3, 128);
  EXPECT_EQ(a->forward(points, 1, Mode::kInfer), b->forward(points, 1, Mode::kInfer));
}

}  // namespace
}  // namespace autorig::models
