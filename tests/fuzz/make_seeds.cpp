// Writes small seed inputs for the fuzz targets (run by tests/fuzz/run.sh):
//   OUT/gltf/  the unit tests' skinned quad as GLB, as .gltf with a data: URI, with
//              EXT_meshopt_compression, with KHR_draco_mesh_compression, with a sparse
//              accessor, as VRM
//   OUT/checkpoint/ a two-tensor checkpoint (float32 with Adam moments, and float16) in
//              fuzz_checkpoint's layout: header JSON, a 0 byte, the blocks
//   OUT/assimp/ that quad as FBX (binary and ASCII), COLLADA, PLY and STL, each behind the
//              one-byte format selector of fuzz_assimp
//   OUT/npz/   tests/fixtures/npz/*.npz as they are
//   OUT/npy/   every member of those archives
// usage: autorig_fuzz_seeds OUT_DIR FIXTURE_DIR
#include "core/mesh/zip_reader.h"
#include "core/nn/checkpoint.h"
#include "tests/mesh/draco_quad.h"
#include "tests/mesh/gltf_test_builder.h"

#include <assimp/Exporter.hpp>
#include <assimp/Importer.hpp>
#include <assimp/scene.h>

#include <meshoptimizer.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace fs = std::filesystem;
using autorig::mesh::testing::GltfBuilder;

namespace {

void write(const fs::path& p, const std::string& bytes) {
  fs::create_directories(p.parent_path());
  std::ofstream(p, std::ios::binary) << bytes;
}

GltfBuilder meshopt_quad() {
  GltfBuilder g = autorig::mesh::testing::skinned_quad();
  const std::vector<float> pos = {-0.5f, 1, 0, 0.5f, 1, 0, 0.5f, 2, 0, -0.5f, 2, 0};
  const std::vector<unsigned> idx = {0, 1, 2, 0, 2, 3};
  std::vector<unsigned char> v(meshopt_encodeVertexBufferBound(4, 12)), i(meshopt_encodeIndexBufferBound(6, 4));
  v.resize(meshopt_encodeVertexBuffer(v.data(), v.size(), pos.data(), 4, 12));
  i.resize(meshopt_encodeIndexBuffer(i.data(), i.size(), idx.data(), 6));
  const int vs = g.view(v), is = g.view(i);
  auto ext = [&](int src, std::size_t len, int stride, int count, const char* mode) {
    return nlohmann::json{{"EXT_meshopt_compression",
                           {{"buffer", 0}, {"byteOffset", g.j["bufferViews"][src]["byteOffset"]}, {"byteLength", len},
                            {"byteStride", stride}, {"count", count}, {"mode", mode}}}};
  };
  g.j["bufferViews"].push_back({{"buffer", 1}, {"byteOffset", 0}, {"byteLength", 48}, {"byteStride", 12},
                                {"extensions", ext(vs, v.size(), 12, 4, "ATTRIBUTES")}});
  g.j["bufferViews"].push_back({{"buffer", 1}, {"byteOffset", 48}, {"byteLength", 12},
                                {"extensions", ext(is, i.size(), 2, 6, "TRIANGLES")}});
  const int n = static_cast<int>(g.j["bufferViews"].size());
  g.j["accessors"][0]["bufferView"] = n - 2;
  g.j["accessors"][1]["bufferView"] = n - 1;
  g.j["buffers"] = nlohmann::json::parse(R"([null, {"byteLength": 60, "extensions": {"EXT_meshopt_compression": {"fallback": true}}}])");
  g.j["extensionsRequired"] = {"EXT_meshopt_compression"};
  return g;
}

GltfBuilder sparse_quad() {
  GltfBuilder g = autorig::mesh::testing::skinned_quad();
  const std::vector<std::uint8_t> idx = {2};
  const std::vector<float> val = {0.5f, 2.5f, 0};
  const int iv = g.view(idx), vv = g.view(val);
  g.j["accessors"][0]["sparse"] = {{"count", 1},
                                   {"indices", {{"bufferView", iv}, {"componentType", autorig::mesh::testing::kUByte}}},
                                   {"values", {{"bufferView", vv}}}};
  return g;
}

// The quad through assimp's exporters; the first byte is fuzz_assimp's format selector.
int assimp_seeds(const std::string& glb, const fs::path& dir) {
  Assimp::Importer importer;
  const aiScene* scene = importer.ReadFileFromMemory(glb.data(), glb.size(), 0, "glb");
  if (scene == nullptr) return 0;
  Assimp::Exporter exporter;
  int written = 0;
  const std::pair<const char*, char> formats[] = {{"fbx", 0}, {"fbxa", 0}, {"collada", 1}, {"ply", 2}, {"stl", 3}};
  for (const auto& [format, selector] : formats) {
    const aiExportDataBlob* blob = exporter.ExportToBlob(scene, format);
    if (blob == nullptr) continue;
    write(dir / (std::string("quad.") + format),
          std::string(1, selector) + std::string(static_cast<const char*>(blob->data), blob->size));
    ++written;
  }
  return written;
}

int checkpoint_seeds(const fs::path& dir) {
  autorig::nn::CheckpointData d;
  d.model_config = {{"model", "ptcnn-skin"}, {"seed", 1}};
  d.params = {{"w", 2, 3}, {"b", 3, 1}};
  d.param_values = {1, 2, 3, 4, 5, 6, 0.5f, -0.5f, 0};
  d.buffers = {{"mean", 3, 1}};
  d.buffer_values = {0, 1, 2};
  d.optimizer.name = "adamw";
  d.optimizer.step = 7;
  d.optimizer.m.assign(9, 0.1f);
  d.optimizer.v.assign(9, 0.01f);
  d.metrics = {{"j2j", 0.01}};
  int written = 0;
  for (const auto storage : {autorig::nn::StorageDtype::kFloat32, autorig::nn::StorageDtype::kFloat16}) {
    d.param_storage = storage;
    const fs::path tmp = dir / "tmp.ckpt";
    fs::create_directories(dir);
    if (!autorig::nn::save_checkpoint(tmp.string(), d).ok()) continue;
    std::ifstream in(tmp, std::ios::binary);
    std::stringstream s;
    s << in.rdbuf();
    const std::string file = s.str();
    fs::remove(tmp);
    std::uint64_t header_len = 0;
    for (int i = 0; i < 8; ++i) header_len |= static_cast<std::uint64_t>(static_cast<unsigned char>(file[12 + i])) << (8 * i);
    const std::string header = file.substr(24, header_len), blocks = file.substr(24 + header_len);
    write(dir / (storage == autorig::nn::StorageDtype::kFloat32 ? "float32" : "float16"),
          header + std::string(1, '\0') + blocks);
    ++written;
  }
  return written;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: %s OUT_DIR FIXTURE_DIR\n", argv[0]);
    return 2;
  }
  const fs::path out = argv[1], fixtures = argv[2];
  GltfBuilder quad = autorig::mesh::testing::skinned_quad();
  write(out / "gltf" / "quad.glb", quad.glb());
  write(out / "gltf" / "quad.gltf", quad.gltf_embedded());
  write(out / "gltf" / "quad_meshopt.glb", meshopt_quad().glb());
  write(out / "gltf" / "quad_draco.glb", autorig::mesh::testing::draco_file(autorig::mesh::testing::encode_draco_quad()).glb());
  write(out / "gltf" / "quad_sparse.glb", sparse_quad().glb());
  const int assimp = assimp_seeds(quad.glb(), out / "assimp");
  const int checkpoints = checkpoint_seeds(out / "checkpoint");
  quad.j["extensions"] = nlohmann::json::parse(R"({"VRM": {"humanoid": {"humanBones": [{"bone": "hips", "node": 0}]}}})");
  write(out / "gltf" / "quad_vrm.glb", quad.glb());
  // OBJ: every face syntax the reader accepts, negative indices, a polygon, comments.
  write(out / "obj" / "quad.obj",
        "# quad\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0 1.0\nvt 0 0\nvn 0 0 1\n"
        "f 1 2 3\nf 1/1 3/1 4/1\nf 1//1 2//1 4//1\nf 1/1/1 2/1/1 3/1/1 4/1/1\nf -4 -3 -2\n"
        "g part\nusemtl m\nl 1 2\n");

  int members = 0;
  for (const auto& e : fs::directory_iterator(fixtures / "npz")) {
    std::ifstream in(e.path(), std::ios::binary);
    std::stringstream s;
    s << in.rdbuf();
    const std::string bytes = s.str();
    write(out / "npz" / e.path().filename(), bytes);
    auto zip = autorig::mesh::ZipReader::open(bytes, e.path().string());
    if (!zip.ok()) continue;
    for (std::size_t k = 0; k < zip->members().size(); ++k)
      if (auto m = zip->extract(k, 1 << 20); m.ok())
        write(out / "npy" / (e.path().stem().string() + "_" + zip->members()[k].name), *m), ++members;
  }
  std::printf("seeds: 6 gltf, %d assimp, %d checkpoint, 1 obj, %d npy in %s\n", assimp, checkpoints, members,
              out.c_str());
  return 0;
}
