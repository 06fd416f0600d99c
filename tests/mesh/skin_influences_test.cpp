#include "core/mesh/skin_influences.h"

#include "core/mesh/bind_pose.h"  // both in one translation unit: their types must not share a name

#include <gtest/gtest.h>

#include <absl/status/statusor.h>

#include <cmath>
#include <limits>
#include <random>
#include <type_traits>

namespace autorig::mesh {
namespace {

// One vertex at the origin, J joints on the x axis at 1, 2, 3, …
struct Case {
  MatrixXf skin;
  Matrix3Xf vertices = Matrix3Xf::Zero(3, 1);
  Matrix3Xf joints;
  explicit Case(const std::vector<float>& w) : skin(static_cast<Eigen::Index>(w.size()), 1) {
    joints = Matrix3Xf::Zero(3, skin.rows());
    for (std::size_t j = 0; j < w.size(); ++j) {
      skin(static_cast<Eigen::Index>(j), 0) = w[j];
      joints(0, static_cast<Eigen::Index>(j)) = 1.f + static_cast<float>(j);
    }
  }
  Influences run(int slots) const {
    auto r = top_influences(skin, slots, vertices, joints);
    EXPECT_TRUE(r.ok()) << r.status();
    return *r;
  }
};

TEST(TopInfluences, KeepsTheFourLargestAndRenormalizes) {
  // 0.05 twice: the tie keeps the lower joint (3) and drops joint 4.
  const Influences r = Case({0.4f, 0.3f, 0.2f, 0.05f, 0.05f}).run(4);
  EXPECT_EQ(r.truncated, 1);
  EXPECT_NEAR(r.max_dropped, 0.05, 1e-7);
  const int joints[4] = {0, 1, 2, 3};
  const double expect[4] = {0.4 / 0.95, 0.3 / 0.95, 0.2 / 0.95, 0.05 / 0.95};
  double sum = 0;
  for (int s = 0; s < 4; ++s) {
    EXPECT_EQ(r.joint(0, s), joints[s]);
    EXPECT_NEAR(r.weight(0, s), expect[s], 1e-7);
    sum += r.weight(0, s);
  }
  EXPECT_NEAR(sum, 1.0, 6e-8);
}

TEST(TopInfluences, OrdersDescendingWhateverTheJointOrder) {
  const Influences r = Case({0.f, 0.125f, 0.f, 0.5f, 0.25f, 0.125f}).run(4);
  EXPECT_EQ(r.truncated, 0);
  const int joints[4] = {3, 4, 1, 5};
  const float expect[4] = {0.5f, 0.25f, 0.125f, 0.125f};  // exact in binary
  for (int s = 0; s < 4; ++s) {
    EXPECT_EQ(r.joint(0, s), joints[s]);
    EXPECT_EQ(r.weight(0, s), expect[s]);
  }
}

TEST(TopInfluences, UnusedSlotsAreJointZeroWeightZero) {
  const Influences r = Case({0.f, 0.f, 3.f, 1.f}).run(8);  // not normalized on input
  EXPECT_EQ(r.joint(0, 0), 2);
  EXPECT_EQ(r.weight(0, 0), 0.75f);
  EXPECT_EQ(r.joint(0, 1), 3);
  EXPECT_EQ(r.weight(0, 1), 0.25f);
  for (int s = 2; s < 8; ++s) {
    EXPECT_EQ(r.joint(0, s), 0);
    EXPECT_EQ(r.weight(0, s), 0.f);
  }
}

TEST(TopInfluences, OneSlotTakesTheLargest) {
  const Influences r = Case({0.2f, 0.7f, 0.1f}).run(1);
  EXPECT_EQ(r.joint(0, 0), 1);
  EXPECT_EQ(r.weight(0, 0), 1.f);
  EXPECT_NEAR(r.max_dropped, 0.3, 1e-7);
}

TEST(TopInfluences, NegativeWeightsCountAsZero) {
  const Influences r = Case({-0.5f, 0.5f, 0.5f}).run(4);
  EXPECT_EQ(r.joint(0, 0), 1);
  EXPECT_EQ(r.weight(0, 0), 0.5f);
  EXPECT_EQ(r.joint(0, 1), 2);
  EXPECT_EQ(r.weight(0, 1), 0.5f);
  EXPECT_EQ(r.weight(0, 2), 0.f);
}

TEST(TopInfluences, UnweightedVertexGoesToTheNearestJoint) {
  Case c({0.f, 0.f, 0.f});
  c.vertices(0, 0) = 2.9f;  // joints at x = 1, 2, 3
  const Influences r = c.run(4);
  EXPECT_EQ(r.unweighted, 1);
  EXPECT_EQ(r.joint(0, 0), 2);
  EXPECT_EQ(r.weight(0, 0), 1.f);
}

TEST(TopInfluences, RejectsNonFiniteWeightsAndBadShapes) {
  Case c({0.5f, std::numeric_limits<float>::quiet_NaN()});
  auto r = top_influences(c.skin, 4, c.vertices, c.joints);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("vertex 0"), std::string_view::npos);
  Case ok({1.f});
  EXPECT_FALSE(top_influences(ok.skin, 0, ok.vertices, ok.joints).ok());
  EXPECT_FALSE(top_influences(ok.skin, 4, Matrix3Xf::Zero(3, 2), ok.joints).ok());
  EXPECT_FALSE(top_influences(ok.skin, 4, ok.vertices, Matrix3Xf::Zero(3, 2)).ok());
}

// Random dense columns: the float sum is 1 within half an ulp of 1, slots descend.
TEST(TopInfluences, SumsToOneOnRandomColumns) {
  std::mt19937 gen(7);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  const Eigen::Index V = 2000, J = 22;
  MatrixXf skin(J, V);
  for (Eigen::Index v = 0; v < V; ++v)
    for (Eigen::Index j = 0; j < J; ++j) skin(j, v) = u(gen) < 0.7f ? 0.f : std::pow(u(gen), 4.f);
  for (int slots : {4, 8}) {
    auto r = top_influences(skin, slots, Matrix3Xf::Zero(3, V), Matrix3Xf::Zero(3, J));
    ASSERT_TRUE(r.ok());
    for (Eigen::Index v = 0; v < V; ++v) {
      double sum = 0;
      for (int s = 0; s < slots; ++s) {
        sum += r->weight(v, s);
        if (s > 0) {
          EXPECT_LE(r->weight(v, s), r->weight(v, s - 1));
        }
        if (r->weight(v, s) == 0.f) {
          EXPECT_EQ(r->joint(v, s), 0);
        }
      }
      EXPECT_LE(std::abs(sum - 1.0), 6e-8) << "vertex " << v;
    }
  }
}

// The importers' compressed rows (bind_pose.h) were also called mesh::Influences: two
// layouts under one name in one program (an ODR violation).  The implicit members and
// StatusOr<Influences> of one were linked into the code of the other; the glTF importer's
// move of its rows then read past them (ASan, fuzz_predict_request on a skinned GLB).
TEST(TopInfluences, IsNotTheImportersBindInfluences) {
  static_assert(!std::is_same_v<Influences, BindInfluences>);
  BindInfluences rows;
  rows.add(1, 0.5f);
  rows.add(2, 0.5f);
  rows.end_vertex();
  absl::StatusOr<BindInfluences> moved_rows = std::move(rows);
  ASSERT_TRUE(moved_rows.ok());
  EXPECT_EQ(moved_rows->vertices(), 1);
  EXPECT_EQ(moved_rows->slots, (std::vector<int>{1, 2}));
  absl::StatusOr<Influences> top = top_influences(Case({0.25f, 0.75f}).skin, 4, Matrix3Xf::Zero(3, 1),
                                                  Matrix3Xf::Zero(3, 2));
  ASSERT_TRUE(top.ok()) << top.status();
  const Influences moved_top = *std::move(top);
  EXPECT_EQ(moved_top.slots, 4);
  EXPECT_EQ(moved_top.joint(0, 0), 1);
  EXPECT_FLOAT_EQ(moved_top.weight(0, 0), 0.75f);
}

}  // namespace
}  // namespace autorig::mesh
