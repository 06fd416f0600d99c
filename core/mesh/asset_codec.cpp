#include "core/mesh/asset_codec.h"

#include <absl/strings/str_cat.h>

#include <cstdint>
#include <cstring>
#include <type_traits>

namespace autorig::mesh {
namespace {

constexpr std::string_view kMagic = "ARASSET1";

class Writer {
 public:
  template <class T>
  void pod(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    out_.append(reinterpret_cast<const char*>(&v), sizeof v);
  }
  void str(const std::string& s) {
    pod(static_cast<std::uint32_t>(s.size()));
    out_ += s;
  }
  void raw(const void* p, std::size_t n) { out_.append(static_cast<const char*>(p), n); }
  std::string& out() { return out_; }

 private:
  std::string out_;
};

class Reader {
 public:
  explicit Reader(std::string_view in) : in_(in) {}
  template <class T>
  bool pod(T& v) {
    if (in_.size() - at_ < sizeof v) return false;
    std::memcpy(&v, in_.data() + at_, sizeof v);
    at_ += sizeof v;
    return true;
  }
  bool str(std::string& s, std::size_t max = 1 << 20) {
    std::uint32_t n = 0;
    if (!pod(n) || n > max || in_.size() - at_ < n) return false;
    s.assign(in_.data() + at_, n);
    at_ += n;
    return true;
  }
  // `count` items of `item` bytes each, checked against what is left before any allocation.
  bool fits(std::uint64_t count, std::size_t item) const { return count <= (in_.size() - at_) / item; }
  bool raw(void* p, std::size_t n) {
    if (in_.size() - at_ < n) return false;
    std::memcpy(p, in_.data() + at_, n);
    at_ += n;
    return true;
  }
  bool done() const { return at_ == in_.size(); }

 private:
  std::string_view in_;
  std::size_t at_ = 0;
};

absl::Status bad(const std::string& what) { return absl::InvalidArgumentError(absl::StrCat("asset stream: ", what)); }

}  // namespace

std::string encode_asset(const RiggedAsset& a) {
  Writer w;
  w.raw(kMagic.data(), kMagic.size());
  w.str(a.source);
  w.str(a.format);
  w.pod(static_cast<std::int32_t>(a.skins));
  w.pod(static_cast<std::uint64_t>(a.vertices.cols()));
  w.raw(a.vertices.data(), sizeof(float) * static_cast<std::size_t>(a.vertices.size()));
  w.pod(static_cast<std::uint64_t>(a.faces.cols()));
  w.raw(a.faces.data(), sizeof(std::int32_t) * static_cast<std::size_t>(a.faces.size()));
  w.pod(static_cast<std::uint32_t>(a.parts.size()));
  for (const MeshPart& p : a.parts) {
    w.str(p.name);
    for (std::int64_t v : {p.vertex_offset, p.vertex_count, p.face_offset, p.face_count}) w.pod(v);
    for (int v : {p.gltf.node, p.gltf.mesh, p.gltf.primitive}) w.pod(static_cast<std::int32_t>(v));
  }
  w.pod(static_cast<std::uint32_t>(a.bones.size()));
  for (const Bone& b : a.bones) {
    w.str(b.name);
    w.pod(static_cast<std::int32_t>(b.parent));
    w.raw(b.bind_world.data(), sizeof(float) * 16);
  }
  std::uint64_t nnz = 0;
  for (Eigen::Index i = 0; i < a.skin.size(); ++i) nnz += a.skin.data()[i] != 0.0f ? 1 : 0;
  w.pod(nnz);
  for (Eigen::Index v = 0; v < a.skin.cols(); ++v)
    for (Eigen::Index b = 0; b < a.skin.rows(); ++b)
      if (a.skin(b, v) != 0.0f) {
        w.pod(static_cast<std::uint32_t>(b));
        w.pod(static_cast<std::uint32_t>(v));
        w.pod(a.skin(b, v));
      }
  w.pod(static_cast<std::uint32_t>(a.warnings.size()));
  for (const std::string& s : a.warnings) w.str(s);
  w.pod(static_cast<std::uint32_t>(a.humanoid.size()));
  for (const HumanoidBone& h : a.humanoid) {
    w.str(h.name);
    w.pod(static_cast<std::int32_t>(h.bone));
  }
  return std::move(w.out());
}

absl::StatusOr<RiggedAsset> decode_asset(std::string_view bytes, const ImportLimits& limits) {
  if (bytes.substr(0, kMagic.size()) != kMagic) return bad("not an asset stream (bad magic)");
  Reader r(bytes.substr(kMagic.size()));
  RiggedAsset a;
  std::int32_t skins = 0;
  if (!r.str(a.source) || !r.str(a.format) || !r.pod(skins)) return bad("truncated header");
  a.skins = skins;
  std::uint64_t v = 0, f = 0;
  if (!r.pod(v) || v > static_cast<std::uint64_t>(limits.max_vertices) || !r.fits(v, 12))
    return bad(absl::StrCat("vertex count beyond max_vertices or the stream"));
  a.vertices.resize(3, static_cast<Eigen::Index>(v));
  r.raw(a.vertices.data(), 12 * v);
  if (!r.pod(f) || f > static_cast<std::uint64_t>(limits.max_faces) || !r.fits(f, 12))
    return bad("face count beyond max_faces or the stream");
  a.faces.resize(3, static_cast<Eigen::Index>(f));
  r.raw(a.faces.data(), 12 * f);
  for (Eigen::Index i = 0; i < a.faces.size(); ++i)
    if (a.faces.data()[i] < 0 || static_cast<std::uint64_t>(a.faces.data()[i]) >= v) return bad("face index out of range");
  std::uint32_t n = 0;
  if (!r.pod(n) || !r.fits(n, 4 + 4 * 8 + 3 * 4)) return bad("part count beyond the stream");
  a.parts.resize(n);
  for (MeshPart& p : a.parts) {
    std::int32_t node = 0, mesh = 0, primitive = 0;
    if (!r.str(p.name) || !r.pod(p.vertex_offset) || !r.pod(p.vertex_count) || !r.pod(p.face_offset) ||
        !r.pod(p.face_count) || !r.pod(node) || !r.pod(mesh) || !r.pod(primitive))
      return bad("truncated part");
    if (p.vertex_offset < 0 || p.vertex_count < 0 || p.face_offset < 0 || p.face_count < 0 ||
        static_cast<std::uint64_t>(p.vertex_offset) + static_cast<std::uint64_t>(p.vertex_count) > v ||
        static_cast<std::uint64_t>(p.face_offset) + static_cast<std::uint64_t>(p.face_count) > f)
      return bad(absl::StrCat("part \"", p.name, "\" outside the mesh"));
    p.gltf = {node, mesh, primitive};
  }
  if (!r.pod(n) || n > static_cast<std::uint64_t>(limits.max_bones) || !r.fits(n, 4 + 4 + 64))
    return bad("bone count beyond max_bones or the stream");
  a.bones.resize(n);
  for (std::size_t i = 0; i < a.bones.size(); ++i) {
    Bone& b = a.bones[i];
    std::int32_t parent = 0;
    if (!r.str(b.name) || !r.pod(parent) || !r.raw(b.bind_world.data(), 64)) return bad("truncated bone");
    if (parent < -1 || parent >= static_cast<std::int32_t>(n) || parent == static_cast<std::int32_t>(i))
      return bad(absl::StrCat("bone \"", b.name, "\" has parent ", parent));
    b.parent = parent;
  }
  std::uint64_t nnz = 0;
  if (!r.pod(nnz) || !r.fits(nnz, 12)) return bad("skin entry count beyond the stream");
  if (nnz > 0) {
    if (a.bones.empty()) return bad("skin weights without bones");
    if (a.bones.size() * v * sizeof(float) > static_cast<std::uint64_t>(limits.max_decoded_bytes))
      return bad(absl::StrCat("a skin of ", a.bones.size(), " × ", v, " floats is beyond max_decoded_bytes"));
    a.skin = MatrixXf::Zero(static_cast<Eigen::Index>(a.bones.size()), static_cast<Eigen::Index>(v));
  }
  for (std::uint64_t k = 0; k < nnz; ++k) {
    std::uint32_t bone = 0, vertex = 0;
    float weight = 0;
    r.pod(bone), r.pod(vertex), r.pod(weight);
    if (bone >= a.bones.size() || vertex >= v) return bad("skin entry out of range");
    a.skin(bone, vertex) = weight;
  }
  if (!r.pod(n) || !r.fits(n, 4)) return bad("warning count beyond the stream");
  a.warnings.resize(n);
  for (std::string& s : a.warnings)
    if (!r.str(s)) return bad("truncated warning");
  if (!r.pod(n) || !r.fits(n, 8)) return bad("humanoid count beyond the stream");
  a.humanoid.resize(n);
  for (HumanoidBone& h : a.humanoid) {
    std::int32_t bone = 0;
    if (!r.str(h.name) || !r.pod(bone) || bone < -1 || bone >= static_cast<std::int32_t>(a.bones.size()))
      return bad("bad humanoid entry");
    h.bone = bone;
  }
  if (!r.done()) return bad("trailing bytes");
  return a;
}

}  // namespace autorig::mesh
