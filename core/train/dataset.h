// Training characters, loaded once and kept in memory, split by identity.
//
// A Character is a mesh with its 22-joint StandardRig, normalized to the competition's cube
// (core/mesh/normalize.h) at load; samples (core/train/sample.h) are drawn from it every
// epoch.  Real characters come from files (GLB/VRM/FBX/npz/…, core/mesh/import.h, mapped by
// core/rig/map_rig.h); synthetic ones from core/synth.
//
// Split: every character has an identity; the identities (sorted, then shuffled by
// split_seed) are divided, never the files, so one person's outfits all land on one side.
// For the VALID avatars `<Group>_<F|M>_<n>_<Outfit>` the identity is `<Group>_<F|M>_<n>`;
// other file names are their own identity.  Synthetic characters are generated apart for
// each side (different seeds), so they cannot leak either.
#pragma once

#include "core/mesh/asset.h"
#include "core/nn/thread_pool.h"
#include "core/rig/posing.h"
#include "core/train/train_config.h"

#include <absl/status/statusor.h>

#include <string>
#include <vector>

namespace autorig::train {

struct Character {
  std::string name;      // file stem, or "synth_<seed>"
  std::string identity;  // what the split keeps together
  bool synthetic = false;
  mesh::Matrix3Xf vertices;  // 3 × V, normalized
  mesh::Matrix3Xi faces;     // 3 × F
  rig::JointMatrix joints;   // 3 × 22, normalized
  mesh::MatrixXf skin;       // 22 × V, columns sum to 1
};

struct Dataset {
  std::vector<Character> train, validation;  // real first, then synthetic, each in name order
  std::vector<std::string> warnings;         // skipped files and why
  int real_train = 0, real_validation = 0;   // how many of each side are real
};

// "<Group>_<F|M>_<n>_<Outfit>" → "<Group>_<F|M>_<n>"; anything else → the name itself.
std::string identity_of(const std::string& stem);

// Which identities go to validation: round(fraction · count) of the distinct identities
// (at least 1 when fraction > 0 and there are 2 or more), chosen by a shuffle seeded by
// `seed` of the sorted list.  Deterministic; returns the validation identities, sorted.
std::vector<std::string> validation_identities(std::vector<std::string> identities, double fraction,
                                               std::uint64_t seed);

// The data files named by config.paths: directory entries with an importable extension
// (sorted), the lines of list files, single files.  NotFound for a missing path.
absl::StatusOr<std::vector<std::string>> list_data_files(const DataConfig& config);

// Imports, maps, normalizes and splits.  A file that fails to import, is unrigged or lacks
// one of the 22 joints is skipped with a warning.  `pool` may be null.
absl::StatusOr<Dataset> load_dataset(const DataConfig& config, nn::ThreadPool* pool,
                                     const mesh::ImportLimits& import = {});

// A rigged asset and its StandardRig as a Character (normalized here).  InvalidArgument when
// the skin is not 22 × V or the geometry cannot be normalized.
absl::StatusOr<Character> make_character(std::string name, std::string identity, bool synthetic,
                                         mesh::RiggedAsset asset, rig::StandardRig rig);

}  // namespace autorig::train
