#include "core/mesh/fbx_export.h"

#include "core/mesh/str_cat.h"

#include <assimp/Exporter.hpp>
#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <cstdint>
#include <cstring>
#include <new>

namespace autorig::mesh {
namespace {

constexpr std::size_t kHeader = 27;      // "Kaydara FBX Binary  \0" 0x1A 0x00, uint32 version
constexpr std::size_t kNodeHeader = 25;  // uint64 end, uint64 property count, uint64 property bytes, uint8 name length
constexpr int kMaxDepth = 64;

std::uint64_t u64(std::string_view b, std::size_t at) {
  std::uint64_t v = 0;
  std::memcpy(&v, b.data() + at, 8);
  return v;
}

void put_u64(std::string& out, std::size_t at, std::uint64_t v) { std::memcpy(out.data() + at, &v, 8); }

struct Rewriter {
  std::string_view in;
  std::string out;

  // Copies the node at `at` (ending at its stored end offset), its children closed by a
  // NULL record; returns where the node ended in the input.
  absl::StatusOr<std::size_t> node(std::size_t at, int depth) {
    if (depth > kMaxDepth) return absl::InvalidArgumentError("FBX nodes nest too deep");
    if (at + kNodeHeader > in.size()) return absl::InvalidArgumentError("FBX node header past the end");
    const std::uint64_t end = u64(in, at), props = u64(in, at + 16);
    const std::size_t name = static_cast<unsigned char>(in[at + 24]);
    const std::size_t body = at + kNodeHeader + name;
    if (end > in.size() || end < body || props > end - body)
      return absl::InvalidArgumentError(str_cat("FBX node at ", at, " has offsets outside the file"));
    const std::size_t start = out.size();
    out.append(in.substr(at, kNodeHeader + name + props));
    std::size_t child = body + props;
    const bool nested = child < end;
    while (child < end) {
      if (end - child >= kNodeHeader && u64(in, child) == 0) {  // a NULL record already there
        child += kNodeHeader;
        continue;
      }
      auto next = node(child, depth + 1);
      if (!next.ok()) return next.status();
      if (*next > end) return absl::InvalidArgumentError(str_cat("FBX node at ", child, " ends after its parent"));
      child = *next;
    }
    if (nested) out.append(kNodeHeader, '\0');
    put_u64(out, start, out.size());
    return end;
  }
};

}  // namespace

absl::StatusOr<std::string> close_fbx_node_lists(std::string_view fbx) {
  if (fbx.size() < kHeader || fbx.substr(0, 20) != "Kaydara FBX Binary  ")
    return absl::InvalidArgumentError("not a binary FBX");
  std::uint32_t version = 0;
  std::memcpy(&version, fbx.data() + 23, 4);
  if (version < 7500) return absl::InvalidArgumentError(str_cat("FBX version ", version, ": only 7500 and later"));
  Rewriter r{fbx, std::string(fbx.substr(0, kHeader))};
  std::size_t at = kHeader;
  while (true) {
    if (at + kNodeHeader > fbx.size()) return absl::InvalidArgumentError("FBX top-level list is not closed");
    if (u64(fbx, at) == 0) break;  // the top-level NULL record: it and the footer stay as they are
    auto next = r.node(at, 0);
    if (!next.ok()) return next.status();
    at = *next;
  }
  r.out.append(fbx.substr(at));
  return std::move(r.out);
}

absl::StatusOr<std::string> glb_to_fbx(std::string_view glb, std::string_view what) {
  try {
    Assimp::Importer importer;
    const aiScene* scene = importer.ReadFileFromMemory(glb.data(), glb.size(), aiProcess_ValidateDataStructure, "glb");
    if (scene == nullptr) return absl::InternalError(str_cat(what, ": assimp cannot read the GLB: ", importer.GetErrorString()));
    Assimp::Exporter exporter;
    const aiExportDataBlob* blob = exporter.ExportToBlob(scene, "fbx");
    if (blob == nullptr) return absl::InternalError(str_cat(what, ": assimp's FBX exporter: ", exporter.GetErrorString()));
    return close_fbx_node_lists(std::string_view(static_cast<const char*>(blob->data), blob->size));
  } catch (const std::bad_alloc&) {
    return absl::ResourceExhaustedError(str_cat(what, ": out of memory while writing FBX"));
  }
}

}  // namespace autorig::mesh
