#include "client/convert_command.h"

#include "client/flag_value.h"
#include "core/io/npz_writer.h"
#include "core/mesh/fbx_export.h"
#include "core/mesh/gltf_rig_export.h"
#include "core/mesh/import.h"
#include "core/mesh/normalize.h"
#include "core/mesh/self_contained.h"
#include "core/mesh/skin_transfer.h"
#include "core/rig/map_rig.h"

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace autorig::client {
namespace {

std::string extension(const std::string& path) {
  std::string e = std::filesystem::path(path).extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return e;
}

[[noreturn]] void fail(const std::string& what) { throw std::runtime_error(what); }

void write_npz(const ConvertConfig& c, const mesh::RiggedAsset& asset, const rig::StandardRig& r) {
  io::CompetitionCharacter ch;
  ch.vertices = asset.vertices;
  ch.faces = asset.faces;
  ch.joints = r.joints;
  ch.skin = r.skin;
  ch.parents.assign(rig::kParents.begin(), rig::kParents.end());
  for (const auto name : rig::kJointNames) ch.names.emplace_back(name);
  // The standard joints carry no orientation: each bind frame is a pure translation.
  for (int j = 0; j < rig::kNumJoints; ++j) {
    Eigen::Matrix4f m = Eigen::Matrix4f::Identity();
    m.block<3, 1>(0, 3) = r.joints.col(j);
    ch.matrix_local.push_back(m);
  }
  const auto st = io::save_competition_npz(
      c.out, ch, c.deflate ? io::NpzCompression::kDeflated : io::NpzCompression::kStored);
  if (!st.ok()) fail(std::string(st.message()));
}

void report(std::int64_t truncated, double max_dropped, std::int64_t unweighted, int influences) {
  if (truncated > 0)
    std::printf("  %lld vertices had more than %d influences (largest share dropped %.4f)\n",
                static_cast<long long>(truncated), influences, max_dropped);
  if (unweighted > 0)
    std::printf("  %lld vertices had no weight; bound to their nearest joint\n", static_cast<long long>(unweighted));
}

void write_bytes(const std::string& path, const std::string& bytes) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) fail(path + ": cannot open for writing");
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!f.flush()) fail(path + ": write failed");
}

// The input as a self-contained glTF (core/mesh/self_contained.h: a glTF-family file
// packed, OBJ/FBX/DAE converted keeping materials and textures) comes back as its own scene
// with the rig added (core/mesh/gltf_rig_export.h); anything else, and --normalize, as the
// merged mesh, through the same exporter so that a .vrm gets its humanoid table either way.
void write_glb(const ConvertConfig& c, const mesh::RiggedAsset& asset, const rig::StandardRig& r) {
  std::string bytes;
  if (!c.normalize) {
    auto file = mesh::read_self_contained(c.in);
    if (!file.ok()) fail(std::string(file.status().message()));
    for (const auto& w : file->warnings) std::printf("  warning: %s\n", w.c_str());
    if (mesh::is_gltf_family(file->bytes)) bytes = std::move(file->bytes);
  }
  if (bytes.empty()) {
    mesh::GlbExportOptions o;
    o.naming = c.naming;
    o.max_influences = c.influences;
    auto merged = mesh::export_glb(asset, r, o);
    if (!merged.ok()) fail(std::string(merged.status().message()));
    bytes = std::move(merged->glb);
  }
  // A converted file's vertices are assimp's (one per corner): each takes the weights of the
  // input vertex at its position.
  rig::StandardRig rig = r;
  auto scene_asset = mesh::import_asset_bytes(bytes, "glb");
  if (!scene_asset.ok()) fail(std::string(scene_asset.status().message()));
  if (scene_asset->vertex_count() != asset.vertex_count() || scene_asset->vertices != asset.vertices) {
    mesh::SkinTransferOptions nearest;
    nearest.k = 1;
    nearest.snap_coincident = true;
    rig.skin = mesh::transfer_skin(asset.vertices, r.skin, scene_asset->vertices, nearest);
  }
  auto out = mesh::export_rigged_gltf(bytes, std::nullopt, c.in, rig,
                                      {c.naming, c.influences, c.png_textures, extension(c.out) == ".vrm",
                                       std::filesystem::path(c.in).stem().string()});
  if (!out.ok()) fail(std::string(out.status().message()));
  for (const auto& w : out->warnings) std::printf("  warning: %s\n", w.c_str());
  write_bytes(c.out, out->glb);
  report(out->truncated_vertices, out->max_dropped_weight, out->unweighted_vertices, c.influences);
}

// FBX: the merged mesh and the 22 joints (core/mesh/fbx_export.h); materials stay behind.
void write_fbx(const ConvertConfig& c, const mesh::RiggedAsset& asset, const rig::StandardRig& r) {
  mesh::GlbExportOptions o;
  o.naming = c.naming;
  o.max_influences = c.influences;
  auto merged = mesh::export_glb(asset, r, o);
  if (!merged.ok()) fail(std::string(merged.status().message()));
  auto fbx = mesh::glb_to_fbx(merged->glb, c.in);
  if (!fbx.ok()) fail(std::string(fbx.status().message()));
  write_bytes(c.out, *fbx);
  report(merged->truncated_vertices, merged->max_dropped_weight, merged->unweighted_vertices, c.influences);
}

}  // namespace

ConvertConfig parse_convert_args(const std::vector<std::string>& args) {
  ConvertConfig c;
  std::vector<std::string> positional;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const auto value = [&]() -> const std::string& { return flag_value(args, i); };
    const std::string& a = args[i];
    if (a == "--naming") {
      const std::string& v = value();
      if (v == "vrm") c.naming = mesh::JointNaming::kVrm;
      else if (v == "mixamo") c.naming = mesh::JointNaming::kMixamo;
      else if (v == "standard") c.naming = mesh::JointNaming::kStandard;
      else throw std::invalid_argument("--naming must be vrm, mixamo or standard, not \"" + v + "\"");
    } else if (a == "--influences") {
      const std::string& v = value();
      std::size_t used = 0;
      int n = 0;
      try { n = std::stoi(v, &used); } catch (const std::exception&) { used = 0; }
      if (used != v.size() || n < 1 || n > 8) throw std::invalid_argument("--influences must be 1..8, not \"" + v + "\"");
      c.influences = n;
    } else if (a == "--normalize") {
      c.normalize = true;
    } else if (a == "--allow-missing") {
      c.allow_missing = true;
    } else if (a == "--png-textures") {
      c.png_textures = true;
    } else if (a == "--deflate") {
      c.deflate = true;
    } else if (a.size() > 1 && a[0] == '-') {
      throw std::invalid_argument("unknown option " + a);
    } else {
      positional.push_back(a);
    }
  }
  if (positional.size() != 2) throw std::invalid_argument("usage: rigctl convert IN OUT [options]");
  c.in = positional[0];
  c.out = positional[1];
  const std::string e = extension(c.out);
  if (e != ".glb" && e != ".vrm" && e != ".fbx" && e != ".npz")
    throw std::invalid_argument("OUT must end in .glb, .vrm, .fbx or .npz: " + c.out);
  return c;
}

void convert(const ConvertConfig& c) {
  auto imported = mesh::import_asset(c.in);
  if (!imported.ok()) fail(std::string(imported.status().message()));
  mesh::RiggedAsset& asset = *imported;
  if (!asset.rigged()) fail(c.in + " has no skin to convert");
  rig::StandardRig r = rig::map_to_standard(asset);
  std::printf("%s: %lld vertices, %lld faces, %zu bones\n", c.in.c_str(),
              static_cast<long long>(asset.vertex_count()), static_cast<long long>(asset.face_count()),
              asset.bones.size());
  if (!r.missing.empty()) {
    std::string names;
    for (const auto& m : r.missing) names += (names.empty() ? "" : ", ") + m;
    if (!c.allow_missing)
      fail(c.in + ": joints not found: " + names + " (--allow-missing writes anyway)");
    std::printf("  missing joints (estimated, no weights): %s\n", names.c_str());
  }
  if (c.normalize) mesh::normalize(asset, &r);
  if (extension(c.out) == ".npz") write_npz(c, asset, r);
  else if (extension(c.out) == ".fbx") write_fbx(c, asset, r);
  else write_glb(c, asset, r);  // .glb or .vrm
  std::printf("wrote %s\n", c.out.c_str());
}

int run_convert(const std::vector<std::string>& args) {
  convert(parse_convert_args(args));
  return 0;
}

}  // namespace autorig::client
