// libFuzzer target: the formats rig-server hands to assimp (FBX, COLLADA, PLY, STL) on
// arbitrary bytes, through import_asset_bytes as a Predict or a dataset member reaches them.
// The first byte picks the format hint (what a client's file name would say); the content
// still decides where it is recognizable (FBX and COLLADA magic).
#include "core/mesh/import.h"
#include "core/rig/map_rig.h"

#include <cstddef>
#include <cstdint>
#include <string_view>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  static constexpr const char* kHints[] = {"fbx", "dae", "ply", "stl"};
  const char* hint = kHints[data[0] % 4];
  autorig::mesh::ImportLimits limits;
  limits.max_vertices = 1 << 18;
  limits.max_faces = 1 << 19;
  limits.max_bones = 256;
  limits.max_decoded_bytes = 64 << 20;
  const std::string_view bytes(reinterpret_cast<const char*>(data) + 1, size - 1);
  auto asset = autorig::mesh::import_asset_bytes(bytes, hint, limits, "fuzz");
  if (asset.ok()) (void)autorig::rig::map_to_standard(*asset);
  return 0;
}
