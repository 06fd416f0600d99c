// Parity of every registered model with the PyTorch oracle (tests/reference/oracle.py),
// at the reduced widths of tests/fixtures/<model>/ (regenerate: `make fixtures`).
//
// For each model, in double precision:
//   load params and buffers by name (the name sets and sizes must match exactly);
//   kInfer forward with the fixture's running statistics      vs output_eval.npy
//   (buffers reloaded) kTrain forward                          vs output.npy
//   backward of sum(output · grad_output)                     vs grads/*, grad_joints.npy
//   running statistics after the train forward                vs buffers_after/*
// Tolerance 1e-4 on the relative error of fixture_loader.h.
#include "core/models/model.h"
#include "tests/fixture_loader.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <iostream>
#include <memory>
#include <string>
#include <type_traits>

namespace autorig::models {
namespace {

using testing_fixture = std::map<std::string, autorig::testing::FixtureTensor>;
using autorig::testing::Comparison;
using autorig::testing::FixtureTensor;

constexpr double kTolerance = 1e-4;

struct Fixture {
  std::string dir;
  ModelConfig config;
  Index batch = 0, points = 0;
  testing_fixture params, buffers, grads, buffers_after;
};

Fixture load_fixture(const std::string& name) {
  Fixture f;
  f.dir = autorig::testing::fixture_path(name);
  nlohmann::json j = autorig::testing::load_json(f.dir + "/config.json");
  f.batch = j.at("batch").get<Index>();
  f.points = j.at("points").get<Index>();
  j.erase("batch");  // fixture geometry, not ModelConfig fields
  j.erase("points");
  from_json(j, f.config);
  f.params = autorig::testing::load_tensor_dir(f.dir + "/params");
  f.buffers = autorig::testing::load_tensor_dir(f.dir + "/buffers");
  f.grads = autorig::testing::load_tensor_dir(f.dir + "/grads");
  f.buffers_after = autorig::testing::load_tensor_dir(f.dir + "/buffers_after");
  return f;
}

void report(const Comparison& c, const std::string& model, const std::string& group) {
  const auto diffs = c.diffs();
  std::cout << "[parity] " << model << " " << group << ": " << c.size() << " tensor(s), worst "
            << (diffs.empty() ? std::string("-") : autorig::testing::describe(diffs.front()))
            << "\n";
  const std::string fail = c.failures();
  EXPECT_TRUE(fail.empty()) << model << " " << fail;
}

// M: SkeletonModel<double> or SkinModel<double>.
template <class M>
void check_model(M& model, const Fixture& f) {
  constexpr bool kSkin = std::is_base_of_v<SkinModel<double>, M>;
  const std::string& name = f.config.model;
  auto& store = model.params();

  // 1. The name sets and sizes must match both ways before anything else is meaningful.
  std::vector<std::string> diffs;
  for (const auto& [what, fixture, specs] :
       {std::tuple{"params", &f.params, &store.param_specs()},
        std::tuple{"grads", &f.grads, &store.param_specs()},
        std::tuple{"buffers", &f.buffers, &store.buffer_specs()},
        std::tuple{"buffers_after", &f.buffers_after, &store.buffer_specs()}}) {
    const auto d = autorig::testing::name_differences(*fixture, *specs, what);
    diffs.insert(diffs.end(), d.begin(), d.end());
  }
  ASSERT_TRUE(diffs.empty()) << name << ": fixture and model tensors differ ("
                             << diffs.size() << "):\n"
                             << autorig::testing::join_lines(diffs);

  autorig::testing::copy_into(f.params, store.param_specs(), store.values());
  autorig::testing::copy_into(f.buffers, store.buffer_specs(), store.buffers());

  const Index B = f.batch, N = f.points, J = f.config.num_joints;
  const Mat<double> points = autorig::testing::load_matrix(f.dir + "/points.npy", 3, B * N);
  Mat<double> joints;
  if constexpr (kSkin) joints = autorig::testing::load_matrix(f.dir + "/joints.npy", 3, B * J);
  const Index out_rows = kSkin ? J : 3, out_cols = kSkin ? B * N : B * J;

  auto forward = [&](Mode mode) -> const Mat<double>& {
    if constexpr (kSkin) return model.forward(points, joints, B, mode);
    else return model.forward(points, B, mode);
  };
  auto check_shape = [&](const Mat<double>& out) {
    EXPECT_EQ(out.rows(), out_rows) << name;
    EXPECT_EQ(out.cols(), out_cols) << name;
  };

  // 2. Inference with the fixture's running statistics; it must leave them untouched.
  {
    const Mat<double>& out = forward(Mode::kInfer);
    check_shape(out);
    Comparison c("eval output", kTolerance);
    c.add("output_eval", out, autorig::testing::load_tensor(f.dir + "/output_eval.npy"));
    report(c, name, "eval output");
    Comparison b("buffers after eval (must be unchanged)", kTolerance);
    for (const auto& s : store.buffer_specs())
      b.add(s.name, store.buffers() + s.offset, static_cast<std::size_t>(s.size()),
            f.buffers.at(s.name));
    report(b, name, "buffers after eval");
  }

  // 3. Training forward from the initial statistics, then backward.
  autorig::testing::copy_into(f.buffers, store.buffer_specs(), store.buffers());
  store.zero_grad();
  const Mat<double>& out = forward(Mode::kTrain);
  check_shape(out);
  {
    Comparison c("train output", kTolerance);
    c.add("output", out, autorig::testing::load_tensor(f.dir + "/output.npy"));
    report(c, name, "train output");
  }
  const Mat<double> upstream =
      autorig::testing::load_matrix(f.dir + "/grad_output.npy", out_rows, out_cols);

  Comparison grads("parameter gradients", kTolerance);
  if constexpr (kSkin) {
    const Mat<double>& djoints = model.backward(upstream);
    Comparison gj("joint gradient", kTolerance);
    gj.add("grad_joints", djoints, autorig::testing::load_tensor(f.dir + "/grad_joints.npy"));
    report(gj, name, "joint gradient");
  } else {
    model.backward(upstream);
  }
  for (const auto& s : store.param_specs())
    grads.add(s.name, store.grads() + s.offset, static_cast<std::size_t>(s.size()),
              f.grads.at(s.name));
  report(grads, name, "parameter gradients");

  Comparison after("running statistics after the train forward", kTolerance);
  for (const auto& s : store.buffer_specs())
    after.add(s.name, store.buffers() + s.offset, static_cast<std::size_t>(s.size()),
              f.buffers_after.at(s.name));
  report(after, name, "buffers after train");
}

class ModelParity : public ::testing::TestWithParam<std::string> {};

TEST_P(ModelParity, MatchesOracle) {
  const Fixture f = load_fixture(GetParam());
  ASSERT_EQ(f.config.model, GetParam()) << "config.json names another model";
  if (model_kind(f.config.model) == ModelKind::kSkin) {
    auto model = make_skin_model<double>(f.config);
    check_model(*model, f);
  } else {
    auto model = make_skeleton_model<double>(f.config);
    check_model(*model, f);
  }
}

// Every registered model has a fixture (a new model needs one: extend make_fixtures.py).
TEST(ModelParityCoverage, EveryModelHasAFixture) {
  for (const auto& name : model_names())
    EXPECT_TRUE(std::filesystem::exists(autorig::testing::fixture_path(name + "/config.json")))
        << name << ": no fixture; run `make fixtures`";
}

INSTANTIATE_TEST_SUITE_P(AllModels, ModelParity,
                         ::testing::Values("pct-baseline-skeleton", "pct-baseline-skin",
                                           "ptcnn-skeleton", "ptcnn-noattn-skeleton", "ptcnn-vote-skeleton", "ptcnn-refine-skeleton",
                                           "ptcnn-skin", "ptcnn-bone-skin"),
                         [](const ::testing::TestParamInfo<std::string>& param) {
                           std::string s = param.param;
                           for (char& ch : s)
                             if (ch == '-') ch = '_';
                           return s;
                         });

}  // namespace
}  // namespace autorig::models
