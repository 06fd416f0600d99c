#include "client/eval_command.h"

#include "client/flag_value.h"
#include "core/io/npy.h"
#include "core/mesh/competition_export.h"
#include "core/mesh/import.h"
#include "core/mesh/normalize.h"
#include "core/rig/map_rig.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <string>

namespace autorig::client {
namespace {

namespace fs = std::filesystem;
using Points = Eigen::Matrix<float, 3, Eigen::Dynamic>;

constexpr const char* kGtSkeletonFile = "gt_skeleton.npy";
constexpr const char* kGtSkinFile = "gt_skin.npy";
constexpr const char* kGtVerticesFile = "vertices.npy";

// Metric names in output order.
constexpr const char* kMetricNames[] = {"j2j",         "cd_j2b",         "cd_b2b",     "skin_l1",
                                        "vertex_loss", "skin_precision", "skin_recall"};

struct GroundTruth {
  Points vertices;       // 3 × V
  Points joints;         // 3 × 22
  Eigen::MatrixXf skin;  // 22 × V
};

[[noreturn]] void fail(const std::string& id, const std::string& what) {
  throw std::runtime_error(id + ": " + what);
}

// A (rows, cols) C-order npy as a cols × rows column-major matrix (rows = −1: any).
Eigen::MatrixXf load_transposed(const fs::path& path, std::int64_t rows, std::int64_t cols,
                                const std::string& id) {
  auto a = io::load_npy(path.string());
  if (!a.ok()) fail(id, std::string(a.status().message()));
  if (a->shape.size() != 2 || (rows >= 0 && a->shape[0] != rows) || a->shape[1] != cols) {
    std::string got;
    for (auto d : a->shape) got += (got.empty() ? "" : ",") + std::to_string(d);
    fail(id, path.filename().string() + " must have shape (" +
                 (rows >= 0 ? std::to_string(rows) : std::string("N")) + "," +
                 std::to_string(cols) + "), got (" + got + ")");
  }
  const std::vector<float> data = a->to_float(io::NpyOrder::kC);
  return Eigen::Map<const Eigen::MatrixXf>(data.data(), cols, a->shape[0]);
}

GroundTruth load_ground_truth_dir(const fs::path& dir, const std::string& id) {
  GroundTruth gt;
  for (const char* f : {kGtSkeletonFile, kGtSkinFile, kGtVerticesFile})
    if (!fs::exists(dir / f)) fail(id, "ground truth has no " + std::string(f));
  gt.vertices = load_transposed(dir / kGtVerticesFile, -1, 3, id);
  gt.joints = load_transposed(dir / kGtSkeletonFile, rig::kNumJoints, 3, id);
  gt.skin = load_transposed(dir / kGtSkinFile, gt.vertices.cols(), rig::kNumJoints, id);
  return gt;
}

// A rigged file (npz, GLB, VRM, FBX, …): imported and mapped to the 22 joints, all of which
// must be found — a metric against an estimated joint would be meaningless.
GroundTruth load_ground_truth_file(const fs::path& file, const std::string& id) {
  auto asset = mesh::import_asset(file.string());
  if (!asset.ok()) fail(id, std::string(asset.status().message()));
  if (!asset->rigged()) fail(id, file.filename().string() + " has no skin to compare against");
  rig::StandardRig r = rig::map_to_standard(*asset);
  if (!r.missing.empty()) {
    std::string names;
    for (const auto& m : r.missing) names += (names.empty() ? "" : ", ") + m;
    fail(id, file.filename().string() + " lacks joints: " + names);
  }
  return GroundTruth{std::move(asset->vertices), r.joints, std::move(r.skin)};
}

struct GroundTruthEntry {
  std::string id;
  fs::path path;
  bool is_file = false;
};

// The ground truth: each subdirectory <id>/ (npy layout) and each file <id>.<ext> with an
// extension the importer reads (others, e.g. a glTF's .bin or textures, are skipped),
// sorted by id.  One id given both ways is an error.
std::vector<GroundTruthEntry> ground_truth_entries(const std::string& gt_dir) {
  std::error_code ec;
  if (!fs::is_directory(gt_dir, ec))
    throw std::runtime_error("--gt " + gt_dir + " is not a directory");
  const auto& extensions = mesh::supported_extensions();
  std::vector<GroundTruthEntry> entries;
  for (const auto& entry : fs::directory_iterator(gt_dir)) {
    const std::string name = entry.path().filename().string();
    if (name.empty() || name[0] == '.') continue;
    if (entry.is_directory()) {
      entries.push_back({name, entry.path(), false});
      continue;
    }
    std::string ext = entry.path().extension().string();
    if (!ext.empty()) ext.erase(0, 1);
    std::transform(ext.begin(), ext.end(), ext.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    if (std::find(extensions.begin(), extensions.end(), ext) != extensions.end())
      entries.push_back({entry.path().stem().string(), entry.path(), true});
  }
  std::sort(entries.begin(), entries.end(),
            [](const GroundTruthEntry& a, const GroundTruthEntry& b) { return a.id < b.id; });
  for (std::size_t i = 1; i < entries.size(); ++i)
    if (entries[i].id == entries[i - 1].id)
      throw std::runtime_error("ground truth for " + entries[i].id + " given twice: " +
                               entries[i - 1].path.string() + " and " + entries[i].path.string());
  if (entries.empty()) throw std::runtime_error("no ground truth in " + gt_dir);
  return entries;
}

nlohmann::json score_one(const EvalConfig& config, const GroundTruthEntry& entry) {
  const std::string& id = entry.id;
  const GroundTruth gt = entry.is_file ? load_ground_truth_file(entry.path, id)
                                       : load_ground_truth_dir(entry.path, id);
  auto pred = mesh::read_competition_prediction((fs::path(config.pred_dir) / id).string());
  if (!pred.ok()) fail(id, std::string(pred.status().message()));
  const auto V = gt.vertices.cols();
  if (pred->skin.cols() != V)
    fail(id, "predict_skin.npy has " + std::to_string(pred->skin.cols()) +
                 " rows, the ground truth " + std::to_string(V) + " vertices");

  nlohmann::json item = {{"id", id}, {"vertices", V}};
  try {
    // The competition's cube: the ground truth's vertex bounding box.
    const mesh::Normalization n = mesh::fit_normalization(gt.vertices);
    const Points vertices = n.apply(gt.vertices);
    const Points gt_joints = n.apply(gt.joints);
    const Points pred_joints =
        config.pred_normalized ? Points(pred->joints) : n.apply(pred->joints);
    if (pred->vertices.cols() == V && config.pred_normalized) {
      const double off = (pred->vertices - vertices).cwiseAbs().maxCoeff();
      if (off > 1e-3)
        item["warnings"].push_back("transformed_vertices.npy is " + std::to_string(off) +
                                   " away from the normalized ground truth: "
                                   "prediction in other units? (see --pred-space)");
    } else if (pred->vertices.cols() != 0 && pred->vertices.cols() != V) {
      fail(id, "transformed_vertices.npy has " + std::to_string(pred->vertices.cols()) +
                   " rows, the ground truth " + std::to_string(V) + " vertices");
    }
    const rig::RigScores s =
        rig::score_rig(vertices, gt_joints, gt.skin, pred_joints, &pred->skin, config.metrics);
    item["j2j"] = s.j2j;
    item["cd_j2b"] = s.cd_j2b;
    item["cd_b2b"] = s.cd_b2b;
    item["skin_l1"] = *s.skin_l1;
    item["vertex_loss"] = *s.vertex_loss;
    item["skin_precision"] = *s.skin_precision;
    item["skin_recall"] = *s.skin_recall;
  } catch (const std::invalid_argument& e) {
    fail(id, e.what());
  }
  return item;
}

void print_table(const nlohmann::json& result) {
  std::printf("%-24s %9s", "id", "vertices");
  for (const char* m : kMetricNames) std::printf(" %14s", m);
  std::printf("\n");
  const auto row = [](const std::string& id, const std::string& vertices, const nlohmann::json& v) {
    std::printf("%-24s %9s", id.c_str(), vertices.c_str());
    for (const char* m : kMetricNames) std::printf(" %14.6f", v.at(m).get<double>());
    std::printf("\n");
  };
  for (const auto& item : result["items"])
    row(item["id"].get<std::string>(), std::to_string(item["vertices"].get<long>()), item);
  row("mean (" + std::to_string(result["count"].get<long>()) + ")", "", result["mean"]);
  for (const auto& item : result["items"])
    if (item.contains("warnings"))
      for (const auto& w : item["warnings"])
        std::fprintf(stderr, "warning: %s: %s\n", item["id"].get<std::string>().c_str(),
                     w.get<std::string>().c_str());
}

// A finite number, all of `text`.
double parse_number(const std::string& option, const std::string& text) {
  std::size_t used = 0;
  double x = 0;
  try {
    x = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != text.size() || !std::isfinite(x))
    throw std::invalid_argument(option + ": not a finite number: " + text);
  return x;
}

// A non-negative integer, all of `text`.
std::uint64_t parse_count(const std::string& option, const std::string& text) {
  std::size_t used = 0;
  std::uint64_t x = 0;
  try {
    if (!text.empty() && text[0] != '-') x = std::stoull(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != text.size())
    throw std::invalid_argument(option + ": not a non-negative integer: " + text);
  return x;
}

}  // namespace

EvalConfig parse_eval_args(const std::vector<std::string>& args) {
  EvalConfig c;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    const auto value = [&]() -> const std::string& { return flag_value(args, i); };
    if (a == "--gt") {
      c.gt_dir = value();
    } else if (a == "--pred") {
      c.pred_dir = value();
    } else if (a == "--json") {
      c.json = true;
    } else if (a == "--poses") {
      const std::uint64_t k = parse_count(a, value());
      if (k < 1 || k > 1000) throw std::invalid_argument("--poses must be in [1, 1000]");
      c.metrics.vertex_loss.poses = static_cast<int>(k);
    } else if (a == "--angle") {
      c.metrics.vertex_loss.angle_deg = parse_number(a, value());
    } else if (a == "--seed") {
      c.metrics.vertex_loss.seed = parse_count(a, value());
    } else if (a == "--influence-threshold") {
      c.metrics.influence_threshold = parse_number(a, value());
    } else if (a == "--bone-step") {
      c.metrics.bone_step = parse_number(a, value());
      if (!(c.metrics.bone_step > 0)) throw std::invalid_argument("--bone-step must be positive");
    } else if (a == "--pred-space") {
      const std::string& v = value();
      if (v != "normalized" && v != "original")
        throw std::invalid_argument("--pred-space must be normalized or original");
      c.pred_normalized = v == "normalized";
    } else {
      throw std::invalid_argument("unknown option " + a);
    }
  }
  if (c.gt_dir.empty() || c.pred_dir.empty())
    throw std::invalid_argument("needs --gt DIR and --pred DIR");
  return c;
}

nlohmann::json evaluate_directories(const EvalConfig& config) {
  const std::vector<GroundTruthEntry> entries = ground_truth_entries(config.gt_dir);
  std::string missing;
  for (const auto& e : entries)
    if (!fs::is_directory(fs::path(config.pred_dir) / e.id)) missing += " " + e.id;
  if (!missing.empty())
    throw std::runtime_error("no prediction in " + config.pred_dir + " for:" + missing);

  nlohmann::json result;
  const auto& vl = config.metrics.vertex_loss;
  result["config"] = {{"poses", vl.poses},
                      {"angle_deg", vl.angle_deg},
                      {"seed", vl.seed},
                      {"bone_step", config.metrics.bone_step},
                      {"influence_threshold", config.metrics.influence_threshold},
                      {"pred_space", config.pred_normalized ? "normalized" : "original"}};
  result["items"] = nlohmann::json::array();
  for (const auto& e : entries) result["items"].push_back(score_one(config, e));
  nlohmann::json mean;
  for (const char* m : kMetricNames) {
    double sum = 0;
    for (const auto& item : result["items"]) sum += item[m].get<double>();
    mean[m] = sum / static_cast<double>(entries.size());
  }
  result["mean"] = mean;
  result["count"] = entries.size();
  return result;
}

int run_eval(const std::vector<std::string>& args) {
  const EvalConfig config = parse_eval_args(args);
  const nlohmann::json result = evaluate_directories(config);
  if (config.json)
    std::printf("%s\n", result.dump(2).c_str());
  else
    print_table(result);
  return 0;
}

}  // namespace autorig::client
