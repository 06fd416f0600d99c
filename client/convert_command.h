// `rigctl convert IN OUT [options]`: any supported rigged file → the standard 22-joint rig
// (a studio's Mixamo or VRM character mapped onto core/rig/skeleton.h), written as a rigged
// GLB, a VRM, an FBX (the merged mesh and the joints, core/mesh/fbx_export.h) or the
// competition's npz, chosen by OUT's extension (.glb / .vrm / .fbx / .npz).  A glTF / GLB / VRM
// input comes back as its own scene with the rig added (core/mesh/gltf_rig_export.h).
//
//   --naming vrm|mixamo|standard   joint names in a GLB (default vrm)
//   --influences N                 weights kept per vertex in a GLB, 1..8 (default 4)
//   --normalize                    write in the competition's [−1, 1] cube instead of the
//                                  input's own units and placement
//   --allow-missing                write even if some of the 22 joints were not found
//                                  (their positions estimated, their skin rows zero)
//   --png-textures                 PNG fallbacks for WebP-only textures (Blender 3.4 reads no WebP)
//   --deflate                      deflate the npz members
// Exit status: 0 written, 1 the input could not be read or mapped, 2 a bad command line.
#pragma once

#include "core/mesh/glb_export.h"

#include <string>
#include <vector>

namespace autorig::client {

struct ConvertConfig {
  std::string in, out;
  mesh::JointNaming naming = mesh::JointNaming::kVrm;
  int influences = 4;
  bool normalize = false;
  bool allow_missing = false;
  bool deflate = false;
  bool png_textures = false;
};

// Throws std::invalid_argument on a bad command line (unknown option, bad value, missing
// IN/OUT, OUT not .glb or .npz).
ConvertConfig parse_convert_args(const std::vector<std::string>& args);

// Throws std::runtime_error (naming the file) when the input cannot be imported or mapped,
// or the output cannot be written.  Prints a summary to stdout.
void convert(const ConvertConfig& config);

int run_convert(const std::vector<std::string>& args);

}  // namespace autorig::client
