#include "core/mesh/assimp_gltf.h"

#include "core/mesh/str_cat.h"

#include <assimp/Exporter.hpp>
#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <filesystem>
#include <new>

namespace autorig::mesh {

absl::StatusOr<PackedGlb> assimp_to_glb(const std::string& path, const ImportLimits& limits) {
  std::error_code ec;
  const auto size = std::filesystem::file_size(path, ec);
  if (ec) return absl::NotFoundError(str_cat(path, ": cannot open: ", ec.message()));
  if (static_cast<std::int64_t>(size) > limits.max_file_bytes)
    return absl::InvalidArgumentError(str_cat(path, ": ", size, " bytes exceed the file size limit of ", limits.max_file_bytes));
  try {
    Assimp::Importer importer;
    const aiScene* scene = importer.ReadFile(path, aiProcess_Triangulate | aiProcess_ValidateDataStructure);
    if (scene == nullptr || scene->mRootNode == nullptr)
      return absl::InvalidArgumentError(str_cat(path, ": assimp: ", importer.GetErrorString()));
    Assimp::Exporter exporter;
    const aiExportDataBlob* blob = exporter.ExportToBlob(scene, "glb2");
    if (blob == nullptr)
      return absl::InvalidArgumentError(str_cat(path, ": assimp's glTF exporter: ", exporter.GetErrorString()));
    const std::string dir = std::filesystem::path(path).parent_path().string();
    return pack_glb(std::string_view(static_cast<const char*>(blob->data), blob->size), dir.empty() ? "." : dir,
                    path, limits);
  } catch (const std::bad_alloc&) {
    return absl::ResourceExhaustedError(str_cat(path, ": out of memory while converting"));
  }
}

}  // namespace autorig::mesh
