// `rigctl predict MESH [-o OUT.glb] [--npy DIR] [options]`: RigService.Predict of one mesh
// file, or of every mesh in a directory (several requests in flight).
//
//   -o OUT             the rigged GLB the server returns (MESH a directory: OUT is a
//                      directory, one OUT/<stem>.glb per mesh); for a glTF / GLB / VRM
//                      that is the file's own scene with the rig added.  A .gltf is sent
//                      as one GLB with the buffers and images of its folder it names; an
//                      OBJ (+ MTL, textures), FBX or DAE converted to a GLB that keeps its
//                      materials and textures (core/mesh/self_contained.h).  -o OUT.fbx:
//                      an FBX of the merged mesh and the joints (output_format FBX,
//                      core/mesh/fbx_export.h; materials stay behind).
//   --npy DIR          the competition layout (core/mesh/competition_export.h) in the
//                      competition's normalized cube: predict_skeleton.npy (22,3),
//                      predict_skin.npy (N,22) dense, transformed_vertices.npy (N,3)
//                      (MESH a directory: DIR/<stem>/…)
//   --naming vrm|mixamo   joint names in the GLB (default vrm)
//   --png-textures        PNG fallbacks for WebP-only textures in the GLB (Blender 3.4 reads no WebP)
//   --influences 4|8      weights per vertex in the GLB (default 4)
//   --top-k K          influences per vertex in the response's skin (default 4; 22 with --npy)
//   --seed S           point-sampling seed (same seed, same answer)
//   --joints FILE.npy  the caller's own 22 joints (22,3) in the mesh's units: skin only
//   --concurrency C    requests in flight for a directory (default 4)
// Without -o / --npy it prints the joints.  --json: one object per mesh (a directory:
// {"results": […], "ok": n, "failed": m}).  Exit status: service_client.h (the first
// failure's, for a directory).
#pragma once

#include <string>
#include <vector>

namespace autorig::client {

int run_predict(const std::vector<std::string>& args);

}  // namespace autorig::client
