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
//   OUT/predict/ serialized PredictRequests: a tetrahedron as MeshArrays (plain, with
//              joints and options), as an OBJ file, the quad as GLB and as .gltf, an npz fixture
//   OUT/dataset/ dataset artifacts behind fuzz_dataset's one-byte name selector: zip
//              archives (stored, deflated, with clashing, nested, hidden members, with a zip64
//              end record), an npz fixture read as a zip (numpy's zip64 extra fields) and as
//              itself, one OBJ file
//   OUT/train_config/ the repository's experiments/*.json and a few minimal configs
// usage: autorig_fuzz_seeds OUT_DIR FIXTURE_DIR
#include "autorig/v1/rig_service.pb.h"
#include "core/io/little_endian.h"
#include "core/io/zip_writer.h"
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

std::string read_all(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

const char* const kTetraObj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n";

int predict_seeds(const fs::path& dir, const std::string& glb, const std::string& gltf, const std::string& npz) {
  namespace v1 = ::autorig::v1;
  int written = 0;
  auto put = [&](const std::string& name, const v1::PredictRequest& r) {
    write(dir / name, r.SerializeAsString());
    ++written;
  };
  v1::PredictRequest tetra;
  tetra.set_request_id("seed");
  auto* arrays = tetra.mutable_mesh()->mutable_arrays();
  for (float v : {0.f, 0.f, 0.f, 1.f, 0.f, 0.f, 0.f, 1.f, 0.f, 0.f, 0.f, 1.f}) arrays->add_vertices(v);
  for (int f : {0, 1, 2, 0, 1, 3, 0, 2, 3, 1, 2, 3}) arrays->add_faces(f);
  put("arrays_tetra", tetra);
  v1::PredictRequest full = tetra;
  for (int i = 0; i < 66; ++i) full.add_joints(0.01f * static_cast<float>(i));
  full.mutable_options()->set_return_glb(true);
  full.mutable_options()->set_naming(v1::JOINT_NAMING_MIXAMO);
  full.mutable_options()->set_glb_influences(8);
  full.mutable_options()->set_skin_top_k(22);
  full.mutable_options()->set_seed(7);
  put("arrays_joints_options", full);
  auto file = [&](const std::string& name, const std::string& data, const std::string& hint) {
    v1::PredictRequest r;
    r.set_request_id(name);
    r.mutable_mesh()->mutable_file()->set_data(data);
    r.mutable_mesh()->mutable_file()->set_format_hint(hint);
    r.mutable_options()->set_return_glb(true);
    put("file_" + name, r);
  };
  file("obj", kTetraObj, "obj");
  file("glb", glb, "avatar.vrm");
  file("gltf", gltf, "");
  if (!npz.empty()) file("npz", npz, "npz");
  return written;
}

// A zip's end record replaced by zip64's (the record, its locator, then an end record whose
// counts and offsets are all 0xFF…), which the reader must follow.  The writer makes no zip64.
std::string with_zip64_end(const std::string& zip) {
  const std::size_t eocd = zip.size() - 22;
  auto le = [&](std::size_t at, int n) {
    std::uint64_t v = 0;
    for (int i = 0; i < n; ++i) v |= static_cast<std::uint64_t>(static_cast<unsigned char>(zip[at + static_cast<std::size_t>(i)])) << (8 * i);
    return v;
  };
  const std::uint64_t entries = le(eocd + 10, 2), cd_size = le(eocd + 12, 4), cd_offset = le(eocd + 16, 4);
  std::string out = zip.substr(0, eocd);
  auto put64 = [&](std::uint64_t v) {
    autorig::io::put32(out, static_cast<std::uint32_t>(v));
    autorig::io::put32(out, static_cast<std::uint32_t>(v >> 32));
  };
  const std::uint64_t record_at = out.size();
  autorig::io::put32(out, 0x06064b50);  // zip64 end of central directory
  put64(44);                            // its size after this field
  autorig::io::put16(out, 45);
  autorig::io::put16(out, 45);
  autorig::io::put32(out, 0);
  autorig::io::put32(out, 0);
  put64(entries);
  put64(entries);
  put64(cd_size);
  put64(cd_offset);
  autorig::io::put32(out, 0x07064b50);  // its locator
  autorig::io::put32(out, 0);
  put64(record_at);
  autorig::io::put32(out, 1);
  autorig::io::put32(out, 0x06054b50);  // the end record, pointing on
  autorig::io::put16(out, 0);
  autorig::io::put16(out, 0);
  autorig::io::put16(out, 0xFFFF);
  autorig::io::put16(out, 0xFFFF);
  autorig::io::put32(out, 0xFFFFFFFF);
  autorig::io::put32(out, 0xFFFFFFFF);
  autorig::io::put16(out, 0);
  return out;
}

// fuzz_dataset's name selector: 0 "dataset.zip", 1 "chars.npz", 2 "upload", 3 "hero.glb".
int dataset_seeds(const fs::path& dir, const std::string& npz) {
  int written = 0;
  auto put = [&](const std::string& name, char selector, const std::string& bytes) {
    write(dir / name, std::string(1, selector) + bytes);
    ++written;
  };
  for (const auto compression : {autorig::io::ZipCompression::kStored, autorig::io::ZipCompression::kDeflated}) {
    autorig::io::ZipWriter zip(compression);
    if (!zip.add("chars/tetra.obj", kTetraObj).ok() || !zip.add("more/tetra.obj", kTetraObj).ok() ||
        !zip.add("__MACOSX/._tetra.obj", "meta").ok() || !zip.add("list.txt", "tetra.obj\ntetra-2.obj\n").ok())
      continue;
    const absl::StatusOr<std::string> bytes = zip.finish();
    if (!bytes.ok()) continue;
    const std::string kind = compression == autorig::io::ZipCompression::kStored ? "stored" : "deflated";
    put("zip_" + kind, 0, *bytes);
    put("zip_" + kind + "_by_magic", 2, *bytes);
    if (compression == autorig::io::ZipCompression::kStored) put("zip64_end", 0, with_zip64_end(*bytes));
  }
  if (!npz.empty()) {
    put("npz_as_zip", 0, npz);
    put("npz", 1, npz);
  }
  put("obj", 2, kTetraObj);
  return written;
}

int train_config_seeds(const fs::path& dir, const fs::path& experiments) {
  int written = 0;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(experiments, ec))
    if (e.path().extension() == ".json") write(dir / e.path().filename(), read_all(e.path())), ++written;
  const std::pair<const char*, const char*> minimal[] = {
      {"paths.json", R"({"data": {"paths": ["d"]}})"},
      {"synthetic_skin.json",
       R"({"mode": "skin", "model": {"model": "ptcnn-skin", "embed": 8}, "data": {"synthetic_train": 2, "synthetic_ratio": 0.5}})"},
      {"end_to_end.json",
       R"({"mode": "end_to_end", "model": {"model": "ptcnn-vote-skeleton"}, "skin_model": {"model": "ptcnn-bone-skin"},)"
       R"( "data": {"paths": ["a", "b.txt"]}, "end_to_end": {"ramp_epochs": 3}, "batchnorm": "frozen", "epochs": 3,)"
       R"( "optim": {"variant": "adam", "warmup_epochs": 1}, "validation": {"clouds": 2, "best_metric": "j2j"}})"},
  };
  for (const auto& [name, text] : minimal) write(dir / name, text), ++written;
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
  const std::string quad_glb = quad.glb(), quad_gltf = quad.gltf_embedded();
  write(out / "gltf" / "quad.glb", quad_glb);
  write(out / "gltf" / "quad.gltf", quad_gltf);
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
  std::string first_npz;
  for (const auto& e : fs::directory_iterator(fixtures / "npz")) {
    std::ifstream in(e.path(), std::ios::binary);
    std::stringstream s;
    s << in.rdbuf();
    const std::string bytes = s.str();
    write(out / "npz" / e.path().filename(), bytes);
    if (first_npz.empty() || e.path().filename() == "rig_deflated.npz") first_npz = bytes;
    auto zip = autorig::mesh::ZipReader::open(bytes, e.path().string());
    if (!zip.ok()) continue;
    for (std::size_t k = 0; k < zip->members().size(); ++k)
      if (auto m = zip->extract(k, 1 << 20); m.ok())
        write(out / "npy" / (e.path().stem().string() + "_" + zip->members()[k].name), *m), ++members;
  }
  const int predict = predict_seeds(out / "predict", quad_glb, quad_gltf, first_npz);
  const int datasets = dataset_seeds(out / "dataset", first_npz);
  const int configs = train_config_seeds(out / "train_config", fixtures / ".." / ".." / "experiments");
  std::printf("seeds: 6 gltf, %d assimp, %d checkpoint, 1 obj, %d npy, %d predict, %d dataset, %d train_config in %s\n",
              assimp, checkpoints, members, predict, datasets, configs, out.c_str());
  return 0;
}
