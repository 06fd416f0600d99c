// libFuzzer target: admission of a Predict (server/mesh_validation.h) on arbitrary bytes
// taken as a serialized autorig.v1.PredictRequest (bytes that do not parse are skipped).
// The mesh is whatever the bytes hold: MeshArrays (counts, finiteness, index range,
// extent, surface), a MeshFile (glTF/GLB/VRM, OBJ, npz through core/mesh/import.h), or
// neither; joints and options are checked too.  The server's limits are small here, so a
// hostile count fails fast inside the RSS limit.  As in rig-server, the assimp formats go to
// the sandbox hook, here without a helper (Unimplemented at once): assimp itself has its
// own target, fuzz_assimp, whose hangs would only stall this one.
//
// Beyond "no crash": admitted vertices must normalize (core/mesh/normalize.h, what the
// rigger does first) to finite points, and a decoded file must come back as arrays that pass
// admission as arrays — else abort (a finding): the worker would rig what it cannot.
#include "core/mesh/normalize.h"
#include "server/mesh_validation.h"

#include <absl/strings/str_cat.h>
#include <google/protobuf/stubs/logging.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>

namespace {

namespace v1 = ::autorig::v1;
using autorig::server::ServerConfig;

[[noreturn]] void finding(const char* what, const absl::Status& status) {
  std::fprintf(stderr, "fuzz_predict_request: %s: %s\n", what, status.ToString().c_str());
  std::abort();
}

ServerConfig small_config() {
  ServerConfig config;
  config.max_vertices = 1 << 16;
  config.max_faces = 1 << 17;
  config.max_bones = 256;
  config.max_message_bytes = 1 << 20;  // also the file size limit
  config.max_decoded_bytes = 64 << 20;
  return config;
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  google::protobuf::SetLogHandler(nullptr);  // "invalid UTF-8" on every mutated string field
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const ServerConfig config = small_config();
  static const autorig::sandbox::SandboxLimits no_helper;  // helper "": assimp formats are Unimplemented
  v1::PredictRequest request;
  if (!request.ParseFromArray(data, static_cast<int>(size))) return 0;
  const absl::StatusOr<autorig::server::DecodedPredict> decoded =
      autorig::server::decode_predict_request(request, config, &no_helper);
  if (!decoded.ok()) return 0;
  const v1::MeshArrays& mesh = decoded->item.mesh();
  if (absl::Status st = autorig::server::validate_mesh_arrays(mesh, config, "mesh.arrays"); !st.ok())
    finding("admitted arrays fail validate_mesh_arrays", st);
  const Eigen::Map<const autorig::mesh::Matrix3Xf> vertices(mesh.vertices().data(), 3, mesh.vertices_size() / 3);
  const autorig::mesh::Normalization frame = autorig::mesh::fit_normalization(vertices);  // throws: a finding too
  if (!frame.apply(vertices).allFinite())
    finding("admitted vertices normalize to non-finite points",
            absl::InvalidArgumentError(absl::StrCat("centre ", frame.centre.x(), " ", frame.centre.y(), " ",
                                                    frame.centre.z(), ", scale ", frame.scale)));
  if (request.mesh().source_case() == v1::MeshInput::kFile) {
    // The same mesh as the worker will see it, sent as arrays: admissible too.
    v1::PredictRequest as_arrays = request;
    *as_arrays.mutable_mesh()->mutable_arrays() = mesh;
    if (auto again = autorig::server::decode_predict_request(as_arrays, config, &no_helper); !again.ok())
      finding("a decoded file's arrays are refused as arrays", again.status());
  }
  return 0;
}
