#include "client/predict_command.h"

#include "client/flag_value.h"
#include "client/predict_by_reference.h"
#include "client/predict_output.h"
#include "client/service_client.h"
#include "client/synth_command.h"

#include "core/io/npy.h"
#include "core/mesh/self_contained.h"
#include "core/mesh/import.h"
#include "core/rig/skeleton.h"

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <optional>
#include <thread>

namespace autorig::client {
namespace {

namespace fs = std::filesystem;
namespace v1 = autorig::v1;

struct PredictConfig {
  std::string mesh, glb_out, npy_out;
  v1::PredictOptions options;
  std::optional<std::vector<float>> joints;  // 66, the caller's skeleton
  int concurrency = 4;
  bool top_k_given = false;
};

std::string lower_extension(const fs::path& p) {
  std::string e = p.extension().string();
  if (!e.empty() && e[0] == '.') e.erase(0, 1);
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char ch) { return static_cast<char>(std::tolower(ch)); });
  return e;
}

PredictConfig parse(const std::vector<std::string>& args) {
  PredictConfig c;
  c.options.set_naming(v1::JOINT_NAMING_VRM);
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    const auto value = [&]() -> const std::string& { return flag_value(args, i); };
    if (a == "-o" || a == "--out") c.glb_out = value();
    else if (a == "--npy") c.npy_out = value();
    else if (a == "--png-textures") c.options.set_png_texture_fallback(true);
    else if (a == "--naming") {
      const std::string& v = value();
      if (v == "vrm") c.options.set_naming(v1::JOINT_NAMING_VRM);
      else if (v == "mixamo") c.options.set_naming(v1::JOINT_NAMING_MIXAMO);
      else throw std::invalid_argument("--naming wants vrm or mixamo, got \"" + v + "\"");
    } else if (a == "--influences") {
      const auto n = parse_uint_option(a, value(), 8);
      if (n != 4 && n != 8) throw std::invalid_argument("--influences wants 4 or 8");
      c.options.set_glb_influences(static_cast<std::uint32_t>(n));
    } else if (a == "--top-k") {
      const auto k = parse_uint_option(a, value(), rig::kNumJoints);
      if (k < 1) throw std::invalid_argument("--top-k wants 1..22");
      c.options.set_skin_top_k(static_cast<std::uint32_t>(k));
      c.top_k_given = true;
    } else if (a == "--seed") c.options.set_seed(parse_uint_option(a, value(), ~std::uint64_t{0}));
    else if (a == "--concurrency") {
      c.concurrency = static_cast<int>(parse_uint_option(a, value(), 256));
      if (c.concurrency < 1) throw std::invalid_argument("--concurrency wants at least 1");
    } else if (a == "--joints") {
      const std::string path = value();
      auto arr = io::load_npy(path);
      if (!arr.ok()) throw CommandError(exit_code::kInvalidInput, std::string(arr.status().message()));
      if (arr->shape != std::vector<std::int64_t>{rig::kNumJoints, 3})
        throw CommandError(exit_code::kInvalidInput, path + ": --joints wants an array of shape (22, 3)");
      c.joints = arr->to_float(io::NpyOrder::kC);
    } else if (!a.empty() && a[0] == '-') throw std::invalid_argument("unknown option " + a);
    else if (c.mesh.empty()) c.mesh = a;
    else throw std::invalid_argument("one MESH (a file or a directory), got a second: " + a);
  }
  if (c.mesh.empty()) throw std::invalid_argument("MESH (a file or a directory) is required");
  if (!c.npy_out.empty() && !c.top_k_given) c.options.set_skin_top_k(rig::kNumJoints);
  if (!c.glb_out.empty()) c.options.set_return_glb(true);
  if (lower_extension(c.glb_out) == "vrm") c.options.set_vrm(true);
  return c;
}


std::vector<fs::path> meshes_in(const fs::path& dir) {
  const auto& known = mesh::supported_extensions();
  std::vector<fs::path> files;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (!entry.is_regular_file()) continue;
    if (std::find(known.begin(), known.end(), lower_extension(entry.path())) != known.end())
      files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  return files;
}

struct Outcome {
  nlohmann::json json;
  int code = exit_code::kOk;
  std::string error;
};

// One mesh: request, response, outputs.  Never throws: the outcome carries the failure.
Outcome predict_one(ServiceClient& client, const PredictConfig& c, const fs::path& mesh,
                    const std::string& glb_out, const std::string& npy_out) {
  Outcome out;
  out.json = {{"mesh", mesh.string()}};
  try {
    v1::PredictRequest request;
    // A .gltf goes as one GLB with the buffers and images it references (the server
    // cannot see the folder); every other file as it is.
    absl::StatusOr<mesh::SelfContained> read = mesh::read_self_contained(mesh.string());
    if (!read.ok())
      throw CommandError(read.status().code() == absl::StatusCode::kNotFound ? exit_code::kFailure
                                                                              : exit_code::kInvalidInput,
                         std::string(read.status().message()));
    for (const std::string& w : read->warnings) spdlog::warn("{}: {}", mesh.string(), w);
    std::string bytes = std::move(read->bytes);
    const bool converted = read->format_hint == "glb" && lower_extension(mesh) != "glb";
    auto* file = request.mutable_mesh()->mutable_file();
    file->set_format_hint(converted ? mesh.stem().string() + ".glb" : mesh.filename().string());
    *request.mutable_options() = c.options;
    if (c.joints) request.mutable_joints()->Add(c.joints->begin(), c.joints->end());
    const bool fbx = lower_extension(glb_out) == "fbx";
    if (fbx) request.mutable_options()->set_output_format(v1::OUTPUT_FORMAT_FBX);
    // The bytes are still needed for the npy layout (the vertices, locally imported).
    if (npy_out.empty()) file->set_data(std::move(bytes));
    else file->set_data(bytes);

    v1::PredictResponse response;
    auto ctx = client.context();
    const grpc::Status status = client.stub().Predict(ctx.get(), request, &response);
    if (is_message_size_refusal(status)) {
      spdlog::info("{}: {} bytes are over the server's message limit; sending it by reference (a batch job)",
                   mesh.string(), file->data().size());
      out.json["via_job"] = predict_by_reference(client, file->data(), file->format_hint(), request.options(),
                                                 {glb_out, npy_out});
      if (!glb_out.empty()) out.json[fbx ? "fbx" : "glb"] = glb_out;
      if (!npy_out.empty()) out.json["npy"] = npy_out;
      return out;
    }
    client.check(status, "Predict " + mesh.string());
    out.json.update(response_summary(response));
    if (fbx) {
      if (response.fbx().empty())
        throw CommandError(exit_code::kFailure, "Predict " + mesh.string() + ": the response has no FBX");
      write_bytes(glb_out, response.fbx());
      out.json["fbx"] = glb_out;
    } else if (!glb_out.empty()) {
      if (response.glb().empty())
        throw CommandError(exit_code::kFailure, "Predict " + mesh.string() + ": the response has no GLB");
      write_bytes(glb_out, response.glb());
      out.json["glb"] = glb_out;
    }
    if (!npy_out.empty()) {
      write_competition_layout(npy_out, response, bytes, file->format_hint());
      out.json["npy"] = npy_out;
    }
  } catch (const RpcError& e) {
    out.code = exit_code_for(e.status().error_code());
    out.error = e.what();
    out.json["error"] = {{"code", status_code_name(e.status().error_code())},
                         {"message", e.status().error_message()}};
  } catch (const CommandError& e) {
    out.code = e.code();
    out.error = e.what();
    out.json["error"] = {{"code", "CLIENT"}, {"message", e.what()}};
  } catch (const std::exception& e) {
    out.code = exit_code::kFailure;
    out.error = mesh.string() + ": " + e.what();
    out.json["error"] = {{"code", "CLIENT"}, {"message", out.error}};
  }
  return out;
}

void print_human(const Outcome& o, bool verbose_joints) {
  const auto& j = o.json;
  if (o.code != exit_code::kOk) {
    std::fprintf(stderr, "rigctl predict: %s\n", o.error.c_str());
    return;
  }
  std::printf("%s: %u vertices, batch %u, %.3f s (queue %.3f, compute %.3f), skeleton %s, skin %s\n",
              j["mesh"].get<std::string>().c_str(), j.value("vertices", 0u), j.value("batch_size", 0u),
              j["timings"].value("total_seconds", 0.0), j["timings"].value("queue_seconds", 0.0),
              j["timings"].value("compute_seconds", 0.0),
              j["model"].value("skeleton_model_id", std::string("-")).c_str(),
              j["model"].value("skin_model_id", std::string("-")).c_str());
  for (const auto& w : j.value("warnings", nlohmann::json::array()))
    std::printf("  warning: %s\n", w.get<std::string>().c_str());
  if (j.contains("glb")) std::printf("  wrote %s\n", j["glb"].get<std::string>().c_str());
  if (j.contains("npy"))
    std::printf("  wrote %s/{predict_skeleton,predict_skin,transformed_vertices}.npy\n",
                j["npy"].get<std::string>().c_str());
  if (verbose_joints) {
    const auto& joints = j["joints"];
    const auto& names = j["joint_names"];
    for (std::size_t k = 0; k < joints.size(); ++k)
      std::printf("  %-16s % .4f % .4f % .4f\n", k < names.size() ? names[k].get<std::string>().c_str() : "?",
                  joints[k][0].get<double>(), joints[k][1].get<double>(), joints[k][2].get<double>());
  }
}

}  // namespace

int run_predict(const std::vector<std::string>& raw_args) {
  std::vector<std::string> args = raw_args;
  const ConnectionOptions conn = take_connection_options(args);
  const PredictConfig c = parse(args);
  ServiceClient client(conn);
  const bool print_joints = c.glb_out.empty() && c.npy_out.empty();

  std::error_code ec;
  if (!fs::is_directory(c.mesh, ec)) {
    if (!fs::exists(c.mesh, ec)) throw CommandError(exit_code::kNotFound, c.mesh + ": no such file");
    const Outcome o = predict_one(client, c, c.mesh, c.glb_out, c.npy_out);
    if (conn.json) std::printf("%s\n", o.json.dump().c_str());
    else print_human(o, print_joints);
    if (conn.json && o.code != exit_code::kOk) std::fprintf(stderr, "rigctl predict: %s\n", o.error.c_str());
    return o.code;
  }

  const std::vector<fs::path> files = meshes_in(c.mesh);
  if (files.empty()) throw CommandError(exit_code::kNotFound, c.mesh + ": no mesh files in the directory");
  if (!c.glb_out.empty()) fs::create_directories(c.glb_out);
  std::vector<Outcome> outcomes(files.size());
  std::atomic<std::size_t> next{0};
  std::mutex print_mu;
  const auto worker = [&] {
    for (std::size_t i; (i = next.fetch_add(1)) < files.size();) {
      const std::string stem = files[i].stem().string();
      outcomes[i] = predict_one(client, c, files[i],
                                c.glb_out.empty() ? "" : (fs::path(c.glb_out) / (stem + ".glb")).string(),
                                c.npy_out.empty() ? "" : (fs::path(c.npy_out) / stem).string());
      if (!conn.json) {
        std::lock_guard lock(print_mu);
        print_human(outcomes[i], false);
      }
    }
  };
  std::vector<std::thread> threads;
  const int n = std::min<int>(c.concurrency, static_cast<int>(files.size()));
  for (int t = 0; t < n; ++t) threads.emplace_back(worker);
  for (auto& t : threads) t.join();

  int code = exit_code::kOk, failed = 0;
  nlohmann::json results = nlohmann::json::array();
  for (const auto& o : outcomes) {
    results.push_back(o.json);
    if (o.code != exit_code::kOk) {
      ++failed;
      if (code == exit_code::kOk) code = o.code;
    }
  }
  const int ok = static_cast<int>(files.size()) - failed;
  if (conn.json) {
    std::printf("%s\n", nlohmann::json{{"results", results}, {"ok", ok}, {"failed", failed}}.dump().c_str());
  } else {
    std::printf("%d of %zu meshes rigged\n", ok, files.size());
  }
  if (failed) std::fprintf(stderr, "rigctl predict: %d of %zu meshes failed\n", failed, files.size());
  return code;
}

}  // namespace autorig::client
