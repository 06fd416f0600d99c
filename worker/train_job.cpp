#include "worker/train_job.h"

#include "core/io/bounded_json.h"
#include "core/mesh/zip_reader.h"
#include "core/models/model.h"
#include "core/train/trainer.h"

#include <absl/strings/ascii.h>
#include <absl/strings/match.h>
#include <absl/strings/str_cat.h>

#include <filesystem>
#include <fstream>
#include <set>

namespace autorig::worker {
namespace fs = std::filesystem;
using nlohmann::json;

absl::StatusOr<json> train_config_json(const v1::TrainJobSpec& spec, const std::string& data_dir) {
  json j = json::object();
  if (!spec.model().empty()) j["model"] = json{{"model", spec.model()}};
  if (spec.epochs() > 0) j["epochs"] = spec.epochs();
  if (spec.batch_size() > 0) j["batch_size"] = spec.batch_size();
  if (spec.learning_rate() > 0) j["optim"] = json{{"lr", spec.learning_rate()}};
  if (spec.seed() > 0) j["seed"] = spec.seed();
  if (spec.checkpoint_every_steps() > 0) j["checkpoint_every_steps"] = spec.checkpoint_every_steps();
  bool explicit_mode = false;
  if (!spec.config_json().empty()) {
    absl::StatusOr<json> parsed = io::parse_bounded_json(spec.config_json(), "config_json");
    if (!parsed.ok()) return parsed.status();
    const json& overrides = *parsed;
    if (absl::Status st = train::check_no_local_paths(overrides, "config_json"); !st.ok()) return st;
    if (!overrides.is_object()) return absl::InvalidArgumentError("config_json must be a JSON object");
    explicit_mode = overrides.contains("mode");
    j.merge_patch(overrides);
  }
  if (!explicit_mode && j.contains("model") && j["model"].is_object() && j["model"].contains("model") &&
      j["model"]["model"].is_string()) {
    try {
      j["mode"] = models::model_kind(j["model"]["model"].get<std::string>()) == models::ModelKind::kSkin ? "skin"
                                                                                                       : "skeleton";
    } catch (const std::invalid_argument& e) {
      return absl::InvalidArgumentError(absl::StrCat("model: ", e.what()));
    }
  }
  if (j.contains("data") && !j["data"].is_object()) return absl::InvalidArgumentError("data: expected an object");
  j["data"]["paths"] = json::array({data_dir});
  absl::StatusOr<train::TrainConfig> parsed = train::parse_train_config(j);
  if (!parsed.ok()) return parsed.status();
  return train::to_json(*parsed);
}

namespace {

absl::Status write_file(const fs::path& path, std::string_view bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  out.close();
  if (!out) return absl::InternalError(absl::StrCat("cannot write ", path.string()));
  return absl::OkStatus();
}

// The last path component of a member name, or "" for directories and unusable names.
// The name ends at its first NUL, as Info-ZIP and Python's zipfile read it: the file system
// would cut it there anyway, after the clash check below ("a\0x" and "a" were both written
// as "a", the second over the first; found by fuzz_dataset).
std::string flat_name(const std::string& member) {
  std::string name = member.substr(0, member.find('\0'));
  for (char& c : name)
    if (c == '\\') c = '/';
  const auto slash = name.rfind('/');
  if (slash != std::string::npos) name = name.substr(slash + 1);
  if (name.empty() || name == "." || name == "..") return "";
  return name;
}

bool is_zip(std::string_view bytes, const std::string& name) {
  const std::string lower = absl::AsciiStrToLower(name);
  if (absl::EndsWith(lower, ".npz")) return false;
  return absl::EndsWith(lower, ".zip") || (bytes.size() >= 4 && bytes.substr(0, 4) == std::string_view("PK\x03\x04", 4));
}

}  // namespace

absl::StatusOr<int> unpack_dataset(std::string_view bytes, const std::string& name, const std::string& dir,
                                   const UnpackLimits& limits) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return absl::PermissionDeniedError(absl::StrCat("cannot create ", dir, ": ", ec.message()));
  if (!is_zip(bytes, name)) {
    std::string file = flat_name(name);
    if (file.empty() || file[0] == '.') file = "dataset" + fs::path(file).extension().string();
    if (absl::Status s = write_file(fs::path(dir) / file, bytes); !s.ok()) return s;
    return 1;
  }
  absl::StatusOr<mesh::ZipReader> zip = mesh::ZipReader::open(bytes, name);
  if (!zip.ok()) return zip.status();
  if (zip->members().size() > limits.max_members)
    return absl::ResourceExhaustedError(
        absl::StrCat(name, ": ", zip->members().size(), " members; the limit is ", limits.max_members));
  std::uint64_t total = 0;
  std::set<std::string> used;
  int written = 0;
  for (std::size_t i = 0; i < zip->members().size(); ++i) {
    const std::string file = flat_name(zip->members()[i].name);
    // Directories, and hidden or metadata entries (".DS_Store", "__MACOSX/._x").
    if (file.empty() || file[0] == '.') continue;
    const std::uint64_t left = limits.max_total_bytes - total;
    absl::StatusOr<std::string> data = zip->extract(i, left);
    if (!data.ok()) return data.status();
    total += data->size();
    std::string unique = file;
    for (int n = 2; used.contains(unique); ++n)
      unique = absl::StrCat(fs::path(file).stem().string(), "-", n, fs::path(file).extension().string());
    used.insert(unique);
    if (absl::Status s = write_file(fs::path(dir) / unique, *data); !s.ok()) return s;
    ++written;
  }
  if (written == 0) return absl::InvalidArgumentError(absl::StrCat(name, ": the archive has no files"));
  return written;
}

}  // namespace autorig::worker
