#include "client/export_model_command.h"

#include "core/nn/checkpoint.h"

#include <cstdio>
#include <filesystem>
#include <stdexcept>

namespace autorig::client {

int run_export_model(const std::vector<std::string>& args) {
  std::vector<std::string> paths;
  bool half = true;
  for (const auto& a : args) {
    if (a == "--float32") half = false;
    else if (a.starts_with("--")) throw std::invalid_argument("export-model: unknown option " + a);
    else paths.push_back(a);
  }
  if (paths.size() != 2) throw std::invalid_argument("export-model: needs IN.ckpt OUT.ckpt");
  auto data = nn::load_checkpoint(paths[0]);
  if (!data.ok()) throw std::runtime_error(std::string(data.status().message()));
  data->optimizer = nn::CheckpointOptimizer{};  // a shipped model does not resume training
  data->param_storage = half ? nn::StorageDtype::kFloat16 : nn::StorageDtype::kFloat32;
  if (auto st = nn::save_checkpoint(paths[1], *data); !st.ok())
    throw std::runtime_error(std::string(st.message()));
  std::printf("%s: %zu parameters as %s, %ju bytes\n", paths[1].c_str(), data->param_values.size(),
              half ? "float16" : "float32", static_cast<std::uintmax_t>(std::filesystem::file_size(paths[1])));
  return 0;
}

}  // namespace autorig::client
