#include "client/predict_job_command.h"

#include "client/artifact_commands.h"
#include "client/flag_value.h"
#include "client/job_commands.h"
#include "client/job_watch.h"
#include "client/predict_output.h"
#include "client/service_client.h"
#include "client/synth_command.h"
#include "core/io/zip_writer.h"
#include "core/mesh/import.h"
#include "core/mesh/zip_reader.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <filesystem>
#include <unistd.h>

namespace autorig::client {
namespace {

namespace fs = std::filesystem;
namespace v1 = autorig::v1;

bool ends_with_zip(const std::string& path) {
  const std::string ext = fs::path(path).extension().string();
  return ext == ".zip" || ext == ".ZIP";
}

// The mesh files of a directory (not recursive), zipped into `zip_path` stored (meshes are
// mostly compressed already).  Returns how many.
int zip_directory(const std::string& dir, const std::string& zip_path) {
  const auto& known = mesh::supported_extensions();
  std::vector<fs::path> files;
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    if (!it->is_regular_file(ec)) continue;
    std::string ext = it->path().extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    // glTF .bin buffers travel with their .gltf.
    if (ext == ".bin" || (ext.size() > 1 && std::find(known.begin(), known.end(), ext.substr(1)) != known.end()))
      files.push_back(it->path());
  }
  if (ec) throw CommandError(exit_code::kNotFound, dir + ": " + ec.message());
  std::sort(files.begin(), files.end());
  io::ZipWriter zip;
  for (const fs::path& f : files)
    if (absl::Status s = zip.add(f.filename().string(), read_file_bytes(f.string())); !s.ok())
      throw CommandError(exit_code::kInvalidInput, f.string() + ": " + std::string(s.message()));
  if (zip.size() == 0) throw CommandError(exit_code::kInvalidInput, dir + ": no mesh files in this directory");
  if (absl::Status s = zip.save(zip_path); !s.ok()) throw CommandError(exit_code::kFailure, std::string(s.message()));
  return static_cast<int>(zip.size());
}

}  // namespace

const v1::Artifact* result_artifact(const v1::Job& job) {
  for (const v1::Artifact& a : job.artifacts())
    if (a.kind() == "result") return &a;
  return nullptr;
}

int unpack_archive(const std::string& archive_path, const std::string& dir) {
  const std::string bytes = read_file_bytes(archive_path);
  absl::StatusOr<mesh::ZipReader> reader = mesh::ZipReader::open(bytes, archive_path);
  if (!reader.ok()) throw CommandError(exit_code::kFailure, std::string(reader.status().message()));
  int written = 0;
  for (std::size_t i = 0; i < reader->members().size(); ++i) {
    const std::string& name = reader->members()[i].name;
    if (!name.empty() && name.back() == '/') continue;  // a directory entry
    if (absl::Status s = io::check_zip_member_name(name); !s.ok())
      throw CommandError(exit_code::kFailure, archive_path + ": " + std::string(s.message()));
    absl::StatusOr<std::string> member = reader->extract(i, 4ull << 30);
    if (!member.ok()) throw CommandError(exit_code::kFailure, std::string(member.status().message()));
    write_bytes((fs::path(dir) / name).string(), *member);
    ++written;
  }
  return written;
}

int run_predict_job(const std::vector<std::string>& raw) {
  std::vector<std::string> args = raw;
  const ConnectionOptions conn = take_connection_options(args);
  v1::BatchPredictJobSpec spec;
  std::string input, out, key;
  bool detach = false;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    const auto value = [&]() -> const std::string& { return flag_value(args, i); };
    if (a == "-o" || a == "--out") out = value();
    else if (a == "--glb") spec.mutable_options()->set_return_glb(true);
    else if (a == "--fbx") {
      spec.mutable_options()->set_return_glb(true);
      spec.mutable_options()->set_output_format(v1::OUTPUT_FORMAT_FBX);
    }
    else if (a == "--top-k") spec.mutable_options()->set_skin_top_k(static_cast<std::uint32_t>(parse_uint_option(a, value(), 22)));
    else if (a == "--seed") spec.mutable_options()->set_seed(parse_uint_option(a, value(), ~std::uint64_t{0}));
    else if (a == "--naming") {
      const std::string& n = value();
      if (n == "vrm") spec.mutable_options()->set_naming(v1::JOINT_NAMING_VRM);
      else if (n == "mixamo") spec.mutable_options()->set_naming(v1::JOINT_NAMING_MIXAMO);
      else throw std::invalid_argument("--naming wants vrm or mixamo");
    } else if (a == "--skeleton-model") spec.set_skeleton_model_id(value());
    else if (a == "--skin-model") spec.set_skin_model_id(value());
    else if (a == "--key" || a == "--idempotency-key") key = value();
    else if (a == "--detach") detach = true;
    else if (!a.empty() && a[0] == '-') throw std::invalid_argument("unknown option " + a);
    else if (input.empty()) input = a;
    else throw std::invalid_argument("one PATH or DATASET_ID, got a second: " + a);
  }
  if (input.empty()) throw std::invalid_argument("PATH (a directory of meshes, a zip or a mesh) or DATASET_ID is required");
  if (key.empty()) key = random_idempotency_key("rigctl-batch-");
  if (key.size() > 128) throw std::invalid_argument("--key is at most 128 bytes");

  ServiceClient client(conn);
  std::error_code ec;
  if (fs::is_directory(input, ec)) {
    const fs::path zip_path = fs::temp_directory_path() / ("rigctl-batch-" + std::to_string(::getpid()) + ".zip");
    const int files = zip_directory(input, zip_path.string());
    v1::Artifact a;
    try {
      a = upload_dataset(client, zip_path.string(), fs::path(input).filename().string() + ".zip");
    } catch (...) {
      fs::remove(zip_path, ec);
      throw;
    }
    fs::remove(zip_path, ec);
    if (!conn.json)
      std::printf("uploaded %d mesh file(s) of %s as %s (%llu bytes)\n", files, input.c_str(), a.id().c_str(),
                  static_cast<unsigned long long>(a.bytes()));
    spec.set_dataset_id(a.id());
  } else if (fs::exists(input, ec)) {
    const v1::Artifact a = upload_dataset(client, input);
    if (!conn.json)
      std::printf("uploaded %s as %s (%llu bytes)\n", input.c_str(), a.id().c_str(), static_cast<unsigned long long>(a.bytes()));
    spec.set_dataset_id(a.id());
  } else {
    spec.set_dataset_id(input);  // an artifact id
  }

  v1::SubmitJobRequest request;
  request.set_idempotency_key(key);
  *request.mutable_spec()->mutable_batch_predict() = spec;
  const v1::SubmitJobResponse response = submit_job(client, request);
  if (conn.json) {
    std::printf("%s\n", nlohmann::json{{"job_id", response.job_id()}, {"created", response.created()},
                                       {"idempotency_key", key}, {"dataset_id", spec.dataset_id()}}
                            .dump()
                            .c_str());
  } else {
    std::printf("job %s %s (idempotency key %s)\n", response.job_id().c_str(),
                response.created() ? "submitted" : "already existed", key.c_str());
  }
  std::fflush(stdout);
  if (detach) return exit_code::kOk;

  v1::Job end;
  const int code = follow_job(client, response.job_id(), 0, conn.json, &end);
  if (code != exit_code::kOk) return code;
  const v1::Artifact* result = result_artifact(end);
  if (result == nullptr) throw CommandError(exit_code::kFailure, "job " + end.id() + " succeeded without a result archive");
  const std::string target = out.empty() ? result->name() : out;
  int unpacked = -1;
  if (ends_with_zip(target)) {
    download_artifact(client, result->id(), target);
  } else {
    const std::string part = (fs::path(target).parent_path() / (fs::path(target).filename().string() + ".download.zip")).string();
    download_artifact(client, result->id(), part);
    unpacked = unpack_archive(part, target);
    fs::remove(part, ec);
  }
  if (conn.json) {
    std::printf("%s\n", nlohmann::json{{"job_id", end.id()}, {"artifact_id", result->id()}, {"path", target},
                                       {"unpacked_files", unpacked}}
                            .dump()
                            .c_str());
  } else if (unpacked >= 0) {
    std::printf("results of %s unpacked into %s (%d files; see results.json)\n", end.id().c_str(), target.c_str(), unpacked);
  } else {
    std::printf("results of %s written to %s\n", end.id().c_str(), target.c_str());
  }
  return exit_code::kOk;
}

}  // namespace autorig::client
