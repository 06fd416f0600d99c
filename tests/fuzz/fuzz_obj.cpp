// libFuzzer target: the hand-written Wavefront OBJ reader (core/mesh/obj_import.h) on
// arbitrary bytes, with small limits so a lying file cannot claim much memory.
#include "core/mesh/obj_import.h"

#include <cstddef>
#include <cstdint>
#include <string_view>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  autorig::mesh::ImportLimits limits;
  limits.max_vertices = 1 << 16;
  limits.max_faces = 1 << 17;
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  (void)autorig::mesh::import_obj(text, "fuzz", limits);
  return 0;
}
