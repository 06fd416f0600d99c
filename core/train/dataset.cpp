#include "core/train/dataset.h"

#include "core/mesh/import.h"
#include "core/mesh/normalize.h"
#include "core/nn/rng.h"
#include "core/rig/map_rig.h"
#include "core/synth/humanoid.h"

#include <absl/status/status.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <optional>
#include <set>
#include <stdexcept>

namespace autorig::train {
namespace fs = std::filesystem;

namespace {

// Extensions that can carry a skinned rig (OBJ, PLY and STL cannot).
bool rigged_extension(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  static const std::set<std::string> kRigged = {".glb", ".gltf", ".vrm", ".fbx", ".dae", ".npz"};
  return kRigged.contains(ext);
}

bool is_list_file(const fs::path& p) {
  const std::string ext = p.extension().string();
  return ext == ".txt" || ext == ".list";
}

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r\n");
  return s.substr(b, e - b + 1);
}

// One loaded file: a character, or why it was skipped.
struct Loaded {
  std::optional<Character> character;
  std::string warning;
};

Loaded load_one(const std::string& path, const mesh::ImportLimits& import) {
  Loaded out;
  auto asset = mesh::import_asset(path, import);
  if (!asset.ok()) {
    out.warning = "event=data_skipped file=" + path + " reason=\"" + std::string(asset.status().message()) + "\"";
    return out;
  }
  if (!asset->rigged()) {
    out.warning = "event=data_skipped file=" + path + " reason=unrigged";
    return out;
  }
  rig::StandardRig rig = rig::map_to_standard(*asset);
  if (!rig.missing.empty()) {
    std::string names;
    for (const auto& m : rig.missing) names += (names.empty() ? "" : ",") + m;
    out.warning = "event=data_skipped file=" + path + " reason=missing_joints joints=" + names;
    return out;
  }
  const std::string stem = fs::path(path).stem().string();
  auto c = make_character(stem, identity_of(stem), false, std::move(*asset), std::move(rig));
  if (!c.ok()) {
    out.warning = "event=data_skipped file=" + path + " reason=\"" + std::string(c.status().message()) + "\"";
    return out;
  }
  out.character = std::move(*c);
  return out;
}

void synthesize(const DataConfig& config, int count, std::uint64_t first_seed, nn::ThreadPool* pool,
                std::vector<Character>& out, std::vector<std::string>& warnings) {
  synth::SynthOptions options;
  options.cells_per_height = config.synthetic_cells_per_height;
  options.pose_probability = config.synthetic_pose_probability;
  options.min_vertices = config.synthetic_min_vertices;
  options.max_vertices = config.synthetic_max_vertices;
  std::vector<Loaded> made(static_cast<std::size_t>(count));
  const int tasks = pool ? pool->threads() : 1;
  auto work = [&](int task) {
    synth::HumanoidGenerator generator(options);  // one per thread: it reuses its grids
    for (int i = task; i < count; i += tasks) {
      const std::uint64_t seed = first_seed + static_cast<std::uint64_t>(i);
      const std::string name = "synth_" + std::to_string(seed);
      try {
        synth::SyntheticCharacter s = generator.generate(seed);
        auto c = make_character(name, name, true, std::move(s.asset), std::move(s.rig));
        if (c.ok()) made[static_cast<std::size_t>(i)].character = std::move(*c);
        else made[static_cast<std::size_t>(i)].warning = "event=data_skipped synthetic=" + name +
                                                         " reason=\"" + std::string(c.status().message()) + "\"";
      } catch (const std::exception& e) {
        made[static_cast<std::size_t>(i)].warning =
            "event=data_skipped synthetic=" + name + " reason=\"" + e.what() + "\"";
      }
    }
  };
  if (pool) pool->run(tasks, [&](int t) { work(t); });
  else work(0);
  for (auto& m : made) {
    if (m.character) out.push_back(std::move(*m.character));
    else warnings.push_back(m.warning);
  }
}

}  // namespace

std::string identity_of(const std::string& stem) {
  // <Group>_<F|M>_<n>_<Outfit>: four '_'-separated parts, the second F or M, the third digits.
  std::vector<std::string> parts;
  std::size_t start = 0;
  for (std::size_t i = 0; i <= stem.size(); ++i) {
    if (i == stem.size() || stem[i] == '_') {
      parts.push_back(stem.substr(start, i - start));
      start = i + 1;
    }
  }
  if (parts.size() < 4) return stem;
  if (parts[1] != "F" && parts[1] != "M") return stem;
  if (parts[2].empty() || !std::all_of(parts[2].begin(), parts[2].end(), [](unsigned char c) { return std::isdigit(c); }))
    return stem;
  if (parts[0].empty()) return stem;
  return parts[0] + "_" + parts[1] + "_" + parts[2];
}

std::vector<std::string> validation_identities(std::vector<std::string> identities, double fraction,
                                               std::uint64_t seed) {
  std::sort(identities.begin(), identities.end());
  identities.erase(std::unique(identities.begin(), identities.end()), identities.end());
  const auto n = identities.size();
  std::size_t k = static_cast<std::size_t>(std::llround(fraction * static_cast<double>(n)));
  if (fraction > 0 && k == 0 && n >= 2) k = 1;
  if (k >= n && n > 0) k = n - 1;  // keep at least one identity for training
  nn::Rng rng(seed);
  for (std::size_t i = n; i > 1; --i) std::swap(identities[i - 1], identities[rng.below(i)]);  // Fisher–Yates
  std::vector<std::string> chosen(identities.begin(), identities.begin() + static_cast<std::ptrdiff_t>(k));
  std::sort(chosen.begin(), chosen.end());
  return chosen;
}

absl::StatusOr<std::vector<std::string>> list_data_files(const DataConfig& config) {
  std::vector<std::string> files;
  for (const auto& entry : config.paths) {
    const fs::path p(entry);
    std::error_code ec;
    if (fs::is_directory(p, ec)) {
      std::vector<std::string> found;
      for (const auto& f : fs::directory_iterator(p, ec))
        if (f.is_regular_file() && rigged_extension(f.path())) found.push_back(f.path().string());
      if (ec) return absl::NotFoundError("data: cannot list " + entry + ": " + ec.message());
      std::sort(found.begin(), found.end());
      files.insert(files.end(), found.begin(), found.end());
    } else if (fs::is_regular_file(p, ec) && is_list_file(p)) {
      std::ifstream in(p);
      if (!in) return absl::NotFoundError("data: cannot read list " + entry);
      std::string line;
      while (std::getline(in, line)) {
        line = trim(line);
        if (line.empty() || line[0] == '#') continue;
        const fs::path item(line);
        files.push_back(item.is_absolute() ? item.string() : (p.parent_path() / item).string());
      }
    } else if (fs::is_regular_file(p, ec)) {
      files.push_back(p.string());
    } else {
      return absl::NotFoundError("data: no such file or directory: " + entry);
    }
  }
  if (config.max_files > 0 && files.size() > static_cast<std::size_t>(config.max_files))
    files.resize(static_cast<std::size_t>(config.max_files));
  return files;
}

absl::StatusOr<Character> make_character(std::string name, std::string identity, bool synthetic,
                                         mesh::RiggedAsset asset, rig::StandardRig rig) {
  if (rig.skin.rows() != rig::kNumJoints || rig.skin.cols() != asset.vertex_count())
    return absl::InvalidArgumentError(name + ": skin is not 22 x V");
  if (asset.face_count() == 0) return absl::InvalidArgumentError(name + ": no faces");
  try {
    mesh::normalize(asset, &rig);
  } catch (const std::invalid_argument& e) {
    return absl::InvalidArgumentError(name + ": " + e.what());
  }
  Character c;
  c.name = std::move(name);
  c.identity = std::move(identity);
  c.synthetic = synthetic;
  c.vertices = std::move(asset.vertices);
  c.faces = std::move(asset.faces);
  c.joints = rig.joints;
  c.skin = std::move(rig.skin);
  return c;
}

absl::StatusOr<Dataset> load_dataset(const DataConfig& config, nn::ThreadPool* pool,
                                     const mesh::ImportLimits& import) {
  auto files = list_data_files(config);
  if (!files.ok()) return files.status();
  Dataset d;
  std::vector<Loaded> loaded(files->size());
  const int tasks = pool ? pool->threads() : 1;
  auto work = [&](int task) {
    for (std::size_t i = static_cast<std::size_t>(task); i < files->size(); i += static_cast<std::size_t>(tasks))
      loaded[i] = load_one((*files)[i], import);
  };
  if (pool) pool->run(tasks, [&](int t) { work(t); });
  else work(0);

  std::vector<Character> real;
  for (auto& l : loaded) {
    if (l.character) real.push_back(std::move(*l.character));
    else d.warnings.push_back(l.warning);
  }
  std::vector<std::string> ids;
  for (const auto& c : real) ids.push_back(c.identity);
  const auto val_ids = validation_identities(ids, config.validation_fraction, config.split_seed);
  const std::set<std::string> val(val_ids.begin(), val_ids.end());
  for (auto& c : real) (val.contains(c.identity) ? d.validation : d.train).push_back(std::move(c));
  d.real_train = static_cast<int>(d.train.size());
  d.real_validation = static_cast<int>(d.validation.size());

  synthesize(config, config.synthetic_train, config.synthetic_seed, pool, d.train, d.warnings);
  // Validation synthetic characters: a seed range of their own.
  synthesize(config, config.synthetic_validation, config.synthetic_seed + 1'000'000'000ull, pool,
             d.validation, d.warnings);
  if (d.train.empty()) return absl::FailedPreconditionError("data: no usable training character");
  return d;
}

}  // namespace autorig::train
