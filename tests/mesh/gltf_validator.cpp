#include "tests/mesh/gltf_validator.h"

#include <Eigen/Dense>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <limits>
#include <map>
#include <optional>
#include <set>
#include <sstream>

namespace autorig::gltfcheck {
namespace {

using nlohmann::json;
using tinygltf::Accessor;
using tinygltf::Model;

std::string idx(const char* what, std::size_t i) { return std::string(what) + "[" + std::to_string(i) + "]"; }

// Collects messages, at most max_messages_per_rule of each rule, counting the rest.
class Sink {
 public:
  Sink(GltfValidation& out, std::size_t cap) : out_(out), cap_(cap) {}
  void error(const std::string& rule, const std::string& msg) { add(out_.errors, rule, msg); }
  void warning(const std::string& rule, const std::string& msg) { add(out_.warnings, rule, msg); }
  void finish() {
    for (const auto& [key, n] : counts_)
      if (n > cap_)
        (key.first ? out_.errors : out_.warnings)
            .push_back(key.second + ": " + std::to_string(n - cap_) + " more");
  }

 private:
  void add(std::vector<std::string>& v, const std::string& rule, const std::string& msg) {
    const bool is_error = &v == &out_.errors;
    if (++counts_[{is_error, rule}] <= cap_) v.push_back(rule + ": " + msg);
  }
  GltfValidation& out_;
  std::size_t cap_;
  std::map<std::pair<bool, std::string>, std::size_t> counts_;
};

std::uint32_t u32_at(std::string_view b, std::size_t off) {
  std::uint32_t v;
  std::memcpy(&v, b.data() + off, 4);
  return v;
}

struct Container {
  std::string json_text;
  std::string_view bin;
  bool has_bin = false;
};

// GLB File Format: header, chunk order, alignment and padding.
std::optional<Container> read_container(std::string_view b, Sink& s) {
  if (b.size() < 20) {
    s.error("glb", "file of " + std::to_string(b.size()) + " bytes is shorter than a GLB header and chunk");
    return std::nullopt;
  }
  if (u32_at(b, 0) != 0x46546C67u) { s.error("glb", "bad magic"); return std::nullopt; }
  if (u32_at(b, 4) != 2) s.error("glb", "container version " + std::to_string(u32_at(b, 4)) + ", expected 2");
  if (u32_at(b, 8) != b.size())
    s.error("glb", "header length " + std::to_string(u32_at(b, 8)) + " != file size " + std::to_string(b.size()));
  if (b.size() % 4 != 0) s.error("glb", "file size is not a multiple of 4");
  Container c;
  std::size_t off = 12;
  int chunk = 0;
  while (off + 8 <= b.size()) {
    const std::uint32_t len = u32_at(b, off), type = u32_at(b, off + 4);
    if (len % 4 != 0) s.error("glb", idx("chunk", chunk) + " length " + std::to_string(len) + " is not a multiple of 4");
    if (off + 8 + len > b.size()) {
      s.error("glb", idx("chunk", chunk) + " runs past the end of the file");
      return std::nullopt;
    }
    const std::string_view data = b.substr(off + 8, len);
    if (chunk == 0) {
      if (type != 0x4E4F534Au) { s.error("glb", "first chunk is not JSON"); return std::nullopt; }
      c.json_text = std::string(data);
    } else if (type == 0x004E4942u) {
      if (chunk != 1) s.error("glb", "BIN chunk is not the second chunk");
      if (c.has_bin) s.error("glb", "more than one BIN chunk");
      c.bin = data;
      c.has_bin = true;
    } else if (type == 0x4E4F534Au) {
      s.error("glb", "more than one JSON chunk");
    }
    off += 8 + len;
    ++chunk;
  }
  if (off != b.size()) s.error("glb", "trailing bytes after the last chunk");
  return c;
}

int num_components(int type) { return tinygltf::GetNumComponentsInType(static_cast<std::uint32_t>(type)); }
int component_size(int ct) { return tinygltf::GetComponentSizeInBytes(static_cast<std::uint32_t>(ct)); }
bool valid_component_type(int ct) {
  return ct == 5120 || ct == 5121 || ct == 5122 || ct == 5123 || ct == 5125 || ct == 5126;
}
bool is_matrix(int type) { return type == TINYGLTF_TYPE_MAT2 || type == TINYGLTF_TYPE_MAT3 || type == TINYGLTF_TYPE_MAT4; }

// Byte offset of component c within an element (matrix columns start 4-byte aligned).
std::size_t component_offset(int type, int ct, int c) {
  const std::size_t cs = static_cast<std::size_t>(component_size(ct));
  if (!is_matrix(type)) return static_cast<std::size_t>(c) * cs;
  const int rows = type - 32;
  const std::size_t col_stride = (rows * cs + 3) / 4 * 4;
  return static_cast<std::size_t>(c / rows) * col_stride + static_cast<std::size_t>(c % rows) * cs;
}
std::size_t element_size(int type, int ct) {
  const int n = num_components(type);
  if (!is_matrix(type)) return static_cast<std::size_t>(n * component_size(ct));
  const int rows = type - 32;
  return static_cast<std::size_t>(rows) * ((rows * component_size(ct) + 3) / 4 * 4);
}

// A readable view of an accessor's elements, when it is valid and fits its buffer.
struct Data {
  const unsigned char* base = nullptr;
  std::size_t stride = 0, count = 0;
  int type = 0, ct = 0, n = 0;
  double get(std::size_t i, int c) const {
    const unsigned char* p = base + i * stride + component_offset(type, ct, c);
    switch (ct) {
      case 5120: { std::int8_t v; std::memcpy(&v, p, 1); return v; }
      case 5121: return *p;
      case 5122: { std::int16_t v; std::memcpy(&v, p, 2); return v; }
      case 5123: { std::uint16_t v; std::memcpy(&v, p, 2); return v; }
      case 5125: { std::uint32_t v; std::memcpy(&v, p, 4); return v; }
      default: { float v; std::memcpy(&v, p, 4); return v; }
    }
  }
};

class Validator {
 public:
  Validator(const GltfValidatorOptions& o, GltfValidation& out)
      : o_(o), out_(out), s_(out, o.max_messages_per_rule) {}

  void run(std::string_view bytes) {
    bytes_ = bytes;
    auto c = read_container(bytes, s_);
    if (c) run_container(*c);
    s_.finish();
  }

 private:
  void run_container(const Container& c) {
    try {
      raw_ = json::parse(c.json_text);
    } catch (const std::exception& e) {
      s_.error("json", std::string("JSON chunk does not parse: ") + e.what());
      return;
    }
    check_asset();
    check_glb_buffer(c);
    tinygltf::TinyGLTF loader;
    std::string err, warn;
    // Images are irrelevant here; a no-op loader keeps tinygltf from decoding any.
    loader.SetImageLoader([](tinygltf::Image*, const int, std::string*, std::string*, int, int,
                             const unsigned char*, int, void*) { return true; }, nullptr);
    if (!loader.LoadBinaryFromMemory(&out_.model, &err, &warn,
                                     reinterpret_cast<const unsigned char*>(bytes_.data()),
                                     static_cast<unsigned int>(bytes_.size()))) {
      s_.error("tinygltf", "load failed: " + err);
      return;
    }
    if (!warn.empty()) s_.warning("tinygltf", warn);
    m_ = &out_.model;
    quantized_ = std::find(m_->extensionsUsed.begin(), m_->extensionsUsed.end(), "KHR_mesh_quantization") !=
                 m_->extensionsUsed.end();
    classify_accessors();
    check_buffer_views();
    for (std::size_t i = 0; i < m_->accessors.size(); ++i) check_accessor(i);
    if (!check_nodes()) return;  // world matrices need a valid hierarchy
    check_scenes();
    check_skins();
    for (std::size_t i = 0; i < m_->meshes.size(); ++i) check_mesh(i);
  }

  // --- asset and buffers --------------------------------------------------------------
  void check_asset() {
    if (!raw_.contains("asset") || !raw_["asset"].is_object()) { s_.error("asset", "missing"); return; }
    const auto& a = raw_["asset"];
    if (!a.contains("version") || !a["version"].is_string()) { s_.error("asset", "no version"); return; }
    const std::string v = a["version"];
    if (v.rfind("2.", 0) != 0) s_.error("asset", "version \"" + v + "\" is not 2.x");
    if (a.contains("minVersion") && a["minVersion"].is_string() &&
        std::string(a["minVersion"]) > v)
      s_.error("asset", "minVersion is greater than version");
  }

  void check_glb_buffer(const Container& c) {
    const bool has_buffers = raw_.contains("buffers") && raw_["buffers"].is_array() && !raw_["buffers"].empty();
    if (!has_buffers) {
      if (c.has_bin) s_.warning("glb", "BIN chunk present but no buffers");
      return;
    }
    const auto& b0 = raw_["buffers"][0];
    if (b0.contains("uri")) return;  // buffer 0 is external: the BIN chunk is unused
    if (!c.has_bin) { s_.error("glb", "buffers[0] has no uri but there is no BIN chunk"); return; }
    const std::size_t len = b0.value("byteLength", std::size_t{0});
    if (c.bin.size() < len)
      s_.error("glb", "BIN chunk (" + std::to_string(c.bin.size()) + " bytes) is shorter than buffers[0].byteLength " + std::to_string(len));
    else if (c.bin.size() > len + 3)
      s_.error("glb", "BIN chunk is more than 3 bytes longer than buffers[0].byteLength");
    else
      for (std::size_t i = len; i < c.bin.size(); ++i)
        if (c.bin[i] != '\0') { s_.error("glb", "BIN chunk padding is not zero"); break; }
    bin_ = c.bin;
  }

  std::size_t buffer_length(int b) const {
    return raw_["buffers"][static_cast<std::size_t>(b)].value("byteLength", std::size_t{0});
  }
  // Bytes of buffer b: the BIN chunk for a GLB-stored buffer, else what tinygltf loaded.
  std::string_view buffer_bytes(int b) const {
    const auto& raw = raw_["buffers"][static_cast<std::size_t>(b)];
    if (b == 0 && !raw.contains("uri")) return bin_;
    const auto& d = m_->buffers[static_cast<std::size_t>(b)].data;
    return {reinterpret_cast<const char*>(d.data()), d.size()};
  }

  // --- accessor use --------------------------------------------------------------------
  void classify_accessors() {
    attr_.assign(m_->accessors.size(), false);
    index_.assign(m_->accessors.size(), false);
    ibm_.assign(m_->accessors.size(), false);
    auto mark = [&](std::vector<bool>& v, int a) { if (a >= 0 && static_cast<std::size_t>(a) < v.size()) v[static_cast<std::size_t>(a)] = true; };
    for (const auto& mesh : m_->meshes)
      for (const auto& p : mesh.primitives) {
        for (const auto& [name, a] : p.attributes) mark(attr_, a);
        for (const auto& t : p.targets) for (const auto& [name, a] : t) mark(attr_, a);
        mark(index_, p.indices);
      }
    for (const auto& skin : m_->skins) mark(ibm_, skin.inverseBindMatrices);
    other_ = ibm_;
    for (const auto& anim : m_->animations)
      for (const auto& sampler : anim.samplers) {
        mark(other_, sampler.input);
        mark(other_, sampler.output);
      }
  }

  void check_buffer_views() {
    const auto& raw_views = raw_.value("bufferViews", json::array());
    std::vector<int> attr_users(m_->bufferViews.size(), 0);
    std::vector<bool> used_attr(m_->bufferViews.size(), false), used_index(m_->bufferViews.size(), false),
        used_other(m_->bufferViews.size(), false);
    for (std::size_t a = 0; a < m_->accessors.size(); ++a) {
      const int v = m_->accessors[a].bufferView;
      if (v < 0 || static_cast<std::size_t>(v) >= m_->bufferViews.size()) continue;
      const auto vi = static_cast<std::size_t>(v);
      if (attr_[a]) { used_attr[vi] = true; ++attr_users[vi]; }
      if (index_[a]) used_index[vi] = true;
      if (other_[a]) used_other[vi] = true;  // an unused accessor constrains nothing
    }
    for (std::size_t i = 0; i < m_->bufferViews.size(); ++i) {
      const auto& v = m_->bufferViews[i];
      const std::string where = idx("bufferViews", i);
      if (v.buffer < 0 || static_cast<std::size_t>(v.buffer) >= m_->buffers.size()) {
        s_.error("bufferView", where + ": buffer " + std::to_string(v.buffer) + " does not exist");
        continue;
      }
      if (v.byteLength == 0) s_.error("bufferView", where + ": byteLength must be ≥ 1");
      if (v.byteOffset + v.byteLength > buffer_length(v.buffer))
        s_.error("bufferView", where + ": [" + std::to_string(v.byteOffset) + ", " +
                                   std::to_string(v.byteOffset + v.byteLength) + ") exceeds buffer " +
                                   std::to_string(v.buffer) + " of " + std::to_string(buffer_length(v.buffer)) + " bytes");
      const bool has_stride = i < raw_views.size() && raw_views[i].contains("byteStride");
      if (has_stride) {
        const long st = raw_views[i].value("byteStride", 0L);
        if (st < 4 || st > 252 || st % 4 != 0)
          s_.error("bufferView", where + ": byteStride " + std::to_string(st) + " is not a multiple of 4 in [4, 252]");
        if (used_index[i] || used_other[i])
          s_.error("bufferView", where + ": byteStride on a view that is not only vertex attributes");
      }
      if (used_attr[i] && used_index[i]) s_.error("bufferView", where + ": used for both indices and vertex attributes");
      if (used_attr[i] && used_other[i]) s_.error("bufferView", where + ": used for vertex attributes and other data");
      if (attr_users[i] > 1 && !has_stride)
        s_.error("bufferView", where + ": shared by " + std::to_string(attr_users[i]) + " vertex attribute accessors without byteStride");
      if (v.target == 0) {
        if (used_attr[i] || used_index[i]) s_.warning("bufferView", where + ": no target for vertex data");
      } else if (v.target != 34962 && v.target != 34963) {
        s_.error("bufferView", where + ": invalid target " + std::to_string(v.target));
      } else if ((used_attr[i] && v.target != 34962) || (used_index[i] && v.target != 34963) || used_other[i]) {
        s_.error("bufferView", where + ": target " + std::to_string(v.target) + " does not match its use");
      }
    }
  }

  // Nullopt when the accessor cannot be read (reported by check_accessor).
  std::optional<Data> data(int ai) const {
    if (ai < 0 || static_cast<std::size_t>(ai) >= m_->accessors.size()) return std::nullopt;
    const Accessor& a = m_->accessors[static_cast<std::size_t>(ai)];
    if (a.sparse.isSparse || a.bufferView < 0 || static_cast<std::size_t>(a.bufferView) >= m_->bufferViews.size())
      return std::nullopt;
    if (!valid_component_type(a.componentType) || num_components(a.type) <= 0 || a.count == 0) return std::nullopt;
    const auto& v = m_->bufferViews[static_cast<std::size_t>(a.bufferView)];
    if (v.buffer < 0 || static_cast<std::size_t>(v.buffer) >= m_->buffers.size()) return std::nullopt;
    const std::size_t es = element_size(a.type, a.componentType);
    const std::size_t stride = v.byteStride ? v.byteStride : es;
    if (a.byteOffset + stride * (a.count - 1) + es > v.byteLength) return std::nullopt;
    const std::string_view buf = buffer_bytes(v.buffer);
    if (v.byteOffset + v.byteLength > buf.size()) return std::nullopt;
    Data d;
    d.base = reinterpret_cast<const unsigned char*>(buf.data()) + v.byteOffset + a.byteOffset;
    d.stride = stride;
    d.count = a.count;
    d.type = a.type;
    d.ct = a.componentType;
    d.n = num_components(a.type);
    return d;
  }

  void check_accessor(std::size_t i) {
    const Accessor& a = m_->accessors[i];
    const std::string where = idx("accessors", i);
    if (!valid_component_type(a.componentType)) { s_.error("accessor", where + ": invalid componentType " + std::to_string(a.componentType)); return; }
    if (num_components(a.type) <= 0) { s_.error("accessor", where + ": invalid type"); return; }
    if (a.count == 0) s_.error("accessor", where + ": count must be ≥ 1");
    if (a.normalized && (a.componentType == 5126 || a.componentType == 5125))
      s_.error("accessor", where + ": normalized is only for byte and short components");
    const std::size_t cs = static_cast<std::size_t>(component_size(a.componentType));
    const std::size_t n = static_cast<std::size_t>(num_components(a.type));
    if (!a.minValues.empty() && a.minValues.size() != n) s_.error("accessor", where + ": min has the wrong length");
    if (!a.maxValues.empty() && a.maxValues.size() != n) s_.error("accessor", where + ": max has the wrong length");
    if (a.sparse.isSparse) { s_.warning("accessor", where + ": sparse data not checked"); return; }
    if (a.bufferView < 0) return;  // all zeros: nothing stored to check
    if (static_cast<std::size_t>(a.bufferView) >= m_->bufferViews.size()) { s_.error("accessor", where + ": bufferView does not exist"); return; }
    const auto& v = m_->bufferViews[static_cast<std::size_t>(a.bufferView)];
    if (a.byteOffset % cs != 0) s_.error("alignment", where + ": byteOffset is not a multiple of the component size");
    if ((a.byteOffset + v.byteOffset) % cs != 0) s_.error("alignment", where + ": offset in the buffer is not a multiple of the component size");
    if (v.byteStride % cs != 0) s_.error("alignment", where + ": byteStride is not a multiple of the component size");
    if (attr_[i] && (a.byteOffset % 4 != 0 || v.byteStride % 4 != 0))
      s_.error("alignment", where + ": vertex attribute not aligned to 4 bytes");
    const std::size_t es = element_size(a.type, a.componentType);
    const std::size_t stride = v.byteStride ? v.byteStride : es;
    if (v.byteStride && v.byteStride < es) s_.error("accessor", where + ": byteStride is smaller than an element");
    if (a.count > 0 && a.byteOffset + stride * (a.count - 1) + es > v.byteLength) {
      s_.error("accessor", where + ": does not fit bufferViews[" + std::to_string(a.bufferView) + "]");
      return;
    }
    const auto d = data(static_cast<int>(i));
    if (!d) return;
    // min/max equal to the data (floats compared at single precision), no NaN/Inf.
    std::vector<double> lo(n, std::numeric_limits<double>::infinity()), hi(n, -std::numeric_limits<double>::infinity());
    bool finite = true;
    for (std::size_t e = 0; e < d->count; ++e)
      for (std::size_t c = 0; c < n; ++c) {
        const double x = d->get(e, static_cast<int>(c));
        if (!std::isfinite(x)) { finite = false; continue; }
        lo[c] = std::min(lo[c], x);
        hi[c] = std::max(hi[c], x);
      }
    if (!finite) s_.error("accessor", where + ": contains NaN or infinity");
    auto same = [&](double json_value, double actual) {
      return a.componentType == 5126 ? static_cast<float>(json_value) == static_cast<float>(actual) : json_value == actual;
    };
    for (std::size_t c = 0; c < n && a.minValues.size() == n; ++c)
      if (!same(a.minValues[c], lo[c]))
        s_.error("bounds", where + ": min[" + std::to_string(c) + "] = " + std::to_string(a.minValues[c]) + " but the data's minimum is " + std::to_string(lo[c]));
    for (std::size_t c = 0; c < n && a.maxValues.size() == n; ++c)
      if (!same(a.maxValues[c], hi[c]))
        s_.error("bounds", where + ": max[" + std::to_string(c) + "] = " + std::to_string(a.maxValues[c]) + " but the data's maximum is " + std::to_string(hi[c]));
  }

  // --- nodes, scenes ---------------------------------------------------------------------
  Eigen::Matrix4d local_matrix(const tinygltf::Node& n) const {
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    if (n.matrix.size() == 16) {
      for (int k = 0; k < 16; ++k) m(k % 4, k / 4) = n.matrix[static_cast<std::size_t>(k)];
      return m;
    }
    Eigen::Affine3d t = Eigen::Affine3d::Identity();
    if (n.translation.size() == 3) t.translate(Eigen::Vector3d(n.translation[0], n.translation[1], n.translation[2]));
    if (n.rotation.size() == 4) t.rotate(Eigen::Quaterniond(n.rotation[3], n.rotation[0], n.rotation[1], n.rotation[2]).normalized());
    if (n.scale.size() == 3) t.scale(Eigen::Vector3d(n.scale[0], n.scale[1], n.scale[2]));
    return t.matrix();
  }

  bool has_transform(const tinygltf::Node& n) const {
    return (local_matrix(n) - Eigen::Matrix4d::Identity()).cwiseAbs().maxCoeff() > 0;
  }

  bool check_nodes() {
    const std::size_t N = m_->nodes.size();
    parent_.assign(N, -1);
    bool tree = true;
    for (std::size_t i = 0; i < N; ++i) {
      const auto& n = m_->nodes[i];
      const std::string where = idx("nodes", i);
      for (int c : n.children) {
        if (c < 0 || static_cast<std::size_t>(c) >= N) { s_.error("hierarchy", where + ": child " + std::to_string(c) + " does not exist"); tree = false; continue; }
        if (static_cast<std::size_t>(c) == i) { s_.error("hierarchy", where + " is its own child"); tree = false; continue; }
        if (parent_[static_cast<std::size_t>(c)] >= 0) { s_.error("hierarchy", idx("nodes", static_cast<std::size_t>(c)) + " has more than one parent"); tree = false; continue; }
        parent_[static_cast<std::size_t>(c)] = static_cast<int>(i);
      }
      if (!n.matrix.empty() && (!n.translation.empty() || !n.rotation.empty() || !n.scale.empty()))
        s_.error("node", where + ": both matrix and TRS");
      if (!n.matrix.empty() && n.matrix.size() != 16) s_.error("node", where + ": matrix must have 16 values");
      if (!n.translation.empty() && n.translation.size() != 3) s_.error("node", where + ": translation must have 3 values");
      if (!n.scale.empty() && n.scale.size() != 3) s_.error("node", where + ": scale must have 3 values");
      if (!n.rotation.empty()) {
        if (n.rotation.size() != 4) s_.error("node", where + ": rotation must have 4 values");
        else {
          const double len = std::sqrt(n.rotation[0] * n.rotation[0] + n.rotation[1] * n.rotation[1] + n.rotation[2] * n.rotation[2] + n.rotation[3] * n.rotation[3]);
          if (std::abs(len - 1) > 1e-6) s_.error("node", where + ": rotation is not a unit quaternion");
        }
      }
      if (n.skin >= 0 && (static_cast<std::size_t>(n.skin) >= m_->skins.size())) s_.error("node", where + ": skin does not exist");
      if (n.mesh >= 0 && (static_cast<std::size_t>(n.mesh) >= m_->meshes.size())) s_.error("node", where + ": mesh does not exist");
      if (n.skin >= 0 && n.mesh < 0) s_.error("node", where + ": skin without a mesh");
      if (n.mesh >= 0 && static_cast<std::size_t>(n.mesh) < m_->meshes.size()) {
        const bool skinned_mesh = mesh_is_skinned(m_->meshes[static_cast<std::size_t>(n.mesh)]);
        if (n.skin >= 0 && !skinned_mesh) s_.error("node", where + ": skin on a mesh without JOINTS_0/WEIGHTS_0");
        if (n.skin < 0 && skinned_mesh) s_.error("node", where + ": mesh with JOINTS_0/WEIGHTS_0 but no skin");
        if (n.skin >= 0 && has_transform(n)) {
          if (o_.require_untransformed_skinned_node) s_.error("node", where + ": skinned mesh node has a transform");
          else s_.warning("node", where + ": skinned mesh node's transform is ignored by readers");
        }
      }
    }
    if (!tree) return false;
    // With at most one parent each, a cycle shows as a walk up that never ends.
    for (std::size_t i = 0; i < N; ++i) {
      std::size_t steps = 0;
      for (int p = parent_[i]; p >= 0; p = parent_[static_cast<std::size_t>(p)])
        if (++steps > N) { s_.error("hierarchy", idx("nodes", i) + " is in a cycle"); return false; }
    }
    world_.assign(N, Eigen::Matrix4d::Identity());
    std::vector<bool> done(N, false);
    for (std::size_t i = 0; i < N; ++i) world_of(i, done);
    return true;
  }

  const Eigen::Matrix4d& world_of(std::size_t i, std::vector<bool>& done) {
    if (!done[i]) {
      const int p = parent_[i];
      world_[i] = (p < 0 ? Eigen::Matrix4d::Identity() : world_of(static_cast<std::size_t>(p), done)) * local_matrix(m_->nodes[i]);
      done[i] = true;
    }
    return world_[i];
  }

  std::size_t root_of(std::size_t i) const {
    while (parent_[i] >= 0) i = static_cast<std::size_t>(parent_[i]);
    return i;
  }
  bool is_ancestor_or_self(std::size_t a, std::size_t n) const {
    for (int p = static_cast<int>(n); p >= 0; p = parent_[static_cast<std::size_t>(p)])
      if (static_cast<std::size_t>(p) == a) return true;
    return false;
  }

  static bool mesh_is_skinned(const tinygltf::Mesh& mesh) {
    for (const auto& p : mesh.primitives)
      if (p.attributes.count("JOINTS_0") && p.attributes.count("WEIGHTS_0")) return true;
    return false;
  }

  void check_scenes() {
    for (std::size_t s = 0; s < m_->scenes.size(); ++s)
      for (int n : m_->scenes[s].nodes) {
        if (n < 0 || static_cast<std::size_t>(n) >= m_->nodes.size()) s_.error("scene", idx("scenes", s) + ": node " + std::to_string(n) + " does not exist");
        else if (parent_[static_cast<std::size_t>(n)] >= 0) s_.error("scene", idx("scenes", s) + ": node " + std::to_string(n) + " is not a root");
      }
    if (raw_.contains("scene") && (m_->defaultScene < 0 || static_cast<std::size_t>(m_->defaultScene) >= m_->scenes.size()))
      s_.error("scene", "default scene does not exist");
  }

  // Scenes (by index) whose trees contain node i.
  std::set<std::size_t> scenes_of(std::size_t i) const {
    std::set<std::size_t> out;
    const std::size_t r = root_of(i);
    for (std::size_t s = 0; s < m_->scenes.size(); ++s)
      for (int n : m_->scenes[s].nodes) if (n >= 0 && static_cast<std::size_t>(n) == r) out.insert(s);
    return out;
  }

  // --- skins -----------------------------------------------------------------------------
  void check_skins() {
    for (std::size_t k = 0; k < m_->skins.size(); ++k) {
      const auto& skin = m_->skins[k];
      const std::string where = idx("skins", k);
      if (skin.joints.empty()) { s_.error("skin", where + ": no joints"); continue; }
      std::set<int> seen;
      bool nodes_ok = true;
      for (int j : skin.joints) {
        if (j < 0 || static_cast<std::size_t>(j) >= m_->nodes.size()) { s_.error("skin", where + ": joint node " + std::to_string(j) + " does not exist"); nodes_ok = false; }
        else if (!seen.insert(j).second) s_.error("skin", where + ": joint node " + std::to_string(j) + " listed twice");
      }
      if (!nodes_ok) continue;
      const std::size_t root = root_of(static_cast<std::size_t>(skin.joints[0]));
      for (int j : skin.joints)
        if (root_of(static_cast<std::size_t>(j)) != root) { s_.error("skin", where + ": joints have no common root"); break; }
      if (skin.skeleton >= 0) {
        if (static_cast<std::size_t>(skin.skeleton) >= m_->nodes.size()) s_.error("skin", where + ": skeleton node does not exist");
        else
          for (int j : skin.joints)
            if (!is_ancestor_or_self(static_cast<std::size_t>(skin.skeleton), static_cast<std::size_t>(j))) {
              s_.error("skin", where + ": skeleton is not the common root or an ancestor of it (joint node " + std::to_string(j) + ")");
              break;
            }
      }
      // The common root must be in the scene of every node that instantiates the skin.
      for (std::size_t n = 0; n < m_->nodes.size(); ++n)
        if (m_->nodes[n].skin == static_cast<int>(k))
          for (std::size_t s : scenes_of(n))
            if (!scenes_of(root).count(s)) s_.error("skin", where + ": joints are not in " + idx("scenes", s) + " of " + idx("nodes", n));
      check_inverse_bind_matrices(skin, where);
    }
  }

  void check_inverse_bind_matrices(const tinygltf::Skin& skin, const std::string& where) {
    if (skin.inverseBindMatrices < 0) {
      if (o_.require_rest_bind_pose) s_.warning("skin", where + ": no inverseBindMatrices (identity)");
      return;
    }
    if (static_cast<std::size_t>(skin.inverseBindMatrices) >= m_->accessors.size()) { s_.error("skin", where + ": inverseBindMatrices accessor does not exist"); return; }
    const Accessor& a = m_->accessors[static_cast<std::size_t>(skin.inverseBindMatrices)];
    if (a.type != TINYGLTF_TYPE_MAT4 || a.componentType != 5126) { s_.error("skin", where + ": inverseBindMatrices must be MAT4 float"); return; }
    if (a.count < skin.joints.size()) { s_.error("skin", where + ": " + std::to_string(a.count) + " inverse bind matrices for " + std::to_string(skin.joints.size()) + " joints"); return; }
    const auto d = data(skin.inverseBindMatrices);
    if (!d) return;
    for (std::size_t j = 0; j < skin.joints.size(); ++j) {
      Eigen::Matrix4d ibm;
      for (int c = 0; c < 16; ++c) ibm(c % 4, c / 4) = d->get(j, c);
      const std::string which = where + " joint " + std::to_string(j);
      if (ibm(3, 0) != 0 || ibm(3, 1) != 0 || ibm(3, 2) != 0 || ibm(3, 3) != 1) s_.error("ibm", which + ": fourth row is not 0 0 0 1");
      const double det = ibm.determinant();
      if (!std::isfinite(det) || std::abs(det) < 1e-12) { s_.error("ibm", which + ": matrix is not invertible"); continue; }
      if (o_.require_rest_bind_pose) {
        const Eigen::Matrix4d& w = world_[static_cast<std::size_t>(skin.joints[j])];
        const double scale = std::max(1.0, w.block<3, 1>(0, 3).norm());
        const double err = (w * ibm - Eigen::Matrix4d::Identity()).cwiseAbs().maxCoeff();
        if (err > o_.bind_tolerance * scale)
          s_.error("ibm", which + ": world × inverseBindMatrix differs from identity by " + std::to_string(err));
      }
    }
  }

  // --- meshes ----------------------------------------------------------------------------
  // Parses "NAME_n" (n without leading zeros); -1 if not of that form.
  static int set_index(const std::string& attr, const std::string& prefix) {
    if (attr.rfind(prefix + "_", 0) != 0) return -1;
    const std::string n = attr.substr(prefix.size() + 1);
    if (n.empty() || n.size() > 4 || (n.size() > 1 && n[0] == '0') ||
        !std::all_of(n.begin(), n.end(), [](char ch) { return ch >= '0' && ch <= '9'; }))
      return -1;
    return std::stoi(n);
  }

  // Smallest joint count of the skins the mesh is instantiated with (-1 if none).
  int joint_bound(std::size_t mesh) const {
    int bound = -1;
    for (const auto& n : m_->nodes)
      if (n.mesh == static_cast<int>(mesh) && n.skin >= 0 && static_cast<std::size_t>(n.skin) < m_->skins.size()) {
        const int c = static_cast<int>(m_->skins[static_cast<std::size_t>(n.skin)].joints.size());
        bound = bound < 0 ? c : std::min(bound, c);
      }
    return bound;
  }

  void check_mesh(std::size_t mi) {
    const auto& mesh = m_->meshes[mi];
    if (mesh.primitives.empty()) s_.error("mesh", idx("meshes", mi) + ": no primitives");
    for (std::size_t pi = 0; pi < mesh.primitives.size(); ++pi)
      check_primitive(mesh.primitives[pi], idx("meshes", mi) + "." + idx("primitives", pi), joint_bound(mi));
  }

  const Accessor* accessor(int i) const {
    return i >= 0 && static_cast<std::size_t>(i) < m_->accessors.size() ? &m_->accessors[static_cast<std::size_t>(i)] : nullptr;
  }

  void check_primitive(const tinygltf::Primitive& p, const std::string& where, int joints) {
    std::map<std::string, std::set<int>> sets;
    std::optional<std::size_t> count;
    for (const auto& [name, ai] : p.attributes) {
      const Accessor* a = accessor(ai);
      if (!a) { s_.error("primitive", where + ": " + name + " accessor does not exist"); continue; }
      if (count && *count != a->count) s_.error("primitive", where + ": " + name + " has " + std::to_string(a->count) + " elements, other attributes " + std::to_string(*count));
      count = a->count;
      auto expect = [&](bool ok, const char* what) { if (!ok) s_.error("attribute", where + ": " + name + " must be " + what); };
      const int ct = a->componentType;
      // KHR_mesh_quantization: (normalized) byte / short positions, normalized normals and tangents.
      const bool small_int = ct == 5120 || ct == 5121 || ct == 5122 || ct == 5123;
      const bool signed_norm = (ct == 5120 || ct == 5122) && a->normalized;
      if (name == "POSITION") {
        expect(a->type == TINYGLTF_TYPE_VEC3 && (ct == 5126 || (quantized_ && small_int)),
               quantized_ ? "VEC3 float or (normalized) byte/short" : "VEC3 float");
        if (a->minValues.empty() || a->maxValues.empty()) s_.error("bounds", where + ": POSITION accessor lacks min/max");
      } else if (name == "NORMAL") {
        expect(a->type == TINYGLTF_TYPE_VEC3 && (ct == 5126 || (quantized_ && signed_norm)),
               quantized_ ? "VEC3 float or normalized byte/short" : "VEC3 float");
        if (ct == 5126) check_unit(ai, where + ": NORMAL");
      } else if (name == "TANGENT") {
        expect(a->type == TINYGLTF_TYPE_VEC4 && (ct == 5126 || (quantized_ && signed_norm)),
               quantized_ ? "VEC4 float or normalized byte/short" : "VEC4 float");
      } else if (int n = set_index(name, "JOINTS"); n >= 0) {
        expect(a->type == TINYGLTF_TYPE_VEC4 && (ct == 5121 || ct == 5123) && !a->normalized, "VEC4 unsigned byte/short, not normalized");
        sets["JOINTS"].insert(n);
      } else if (int w = set_index(name, "WEIGHTS"); w >= 0) {
        expect(a->type == TINYGLTF_TYPE_VEC4 && (ct == 5126 || ((ct == 5121 || ct == 5123) && a->normalized)), "VEC4 float or normalized unsigned byte/short");
        sets["WEIGHTS"].insert(w);
      } else if (int t = set_index(name, "TEXCOORD"); t >= 0) {
        sets["TEXCOORD"].insert(t);
      } else if (int c = set_index(name, "COLOR"); c >= 0) {
        sets["COLOR"].insert(c);
      } else if (name.empty() || name[0] != '_') {
        s_.error("attribute", where + ": unknown semantic " + name);
      } else if (ct == 5125) {
        s_.error("attribute", where + ": application-specific " + name + " uses unsigned int");
      }
    }
    if (!p.attributes.count("POSITION")) s_.warning("primitive", where + ": no POSITION");
    for (const auto& [sem, ids] : sets)
      if (!ids.empty() && (*ids.begin() != 0 || *ids.rbegin() != static_cast<int>(ids.size()) - 1))
        s_.error("attribute", where + ": " + sem + "_n sets are not consecutive from 0");
    if (sets["JOINTS"].size() != sets["WEIGHTS"].size())
      s_.error("attribute", where + ": " + std::to_string(sets["JOINTS"].size()) + " JOINTS sets but " + std::to_string(sets["WEIGHTS"].size()) + " WEIGHTS sets");
    const int mode = p.mode < 0 ? TINYGLTF_MODE_TRIANGLES : p.mode;
    if (mode > 6) s_.error("primitive", where + ": invalid mode " + std::to_string(mode));
    if (count) check_indices(p, where, *count, mode);
    const std::size_t nsets = std::min(sets["JOINTS"].size(), sets["WEIGHTS"].size());
    if (nsets > 0 && count) check_skinning(p, where, *count, nsets, joints);
  }

  void check_unit(int ai, const std::string& where) {
    const auto d = data(ai);
    if (!d || d->n != 3) return;
    for (std::size_t e = 0; e < d->count; ++e) {
      const double len = std::sqrt(d->get(e, 0) * d->get(e, 0) + d->get(e, 1) * d->get(e, 1) + d->get(e, 2) * d->get(e, 2));
      if (std::abs(len - 1) > o_.unit_length_tolerance) s_.error("normal", where + "[" + std::to_string(e) + "] has length " + std::to_string(len));
    }
  }

  void check_indices(const tinygltf::Primitive& p, const std::string& where, std::size_t vertices, int mode) {
    std::size_t n = vertices;
    if (p.indices >= 0) {
      const Accessor* a = accessor(p.indices);
      if (!a) { s_.error("indices", where + ": accessor does not exist"); return; }
      if (a->type != TINYGLTF_TYPE_SCALAR || a->normalized || (a->componentType != 5121 && a->componentType != 5123 && a->componentType != 5125))
        s_.error("indices", where + ": must be SCALAR unsigned byte/short/int, not normalized");
      n = a->count;
      if (const auto d = data(p.indices); d && d->n == 1) {
        const double restart = a->componentType == 5121 ? 255.0 : a->componentType == 5123 ? 65535.0 : 4294967295.0;
        for (std::size_t e = 0; e < d->count; ++e) {
          const double v = d->get(e, 0);
          if (v >= static_cast<double>(vertices)) s_.error("indices", where + ": index " + std::to_string(static_cast<long long>(v)) + " ≥ vertex count " + std::to_string(vertices));
          if (v == restart) s_.error("indices", where + ": contains the primitive restart value");
        }
      }
    }
    if (mode == TINYGLTF_MODE_TRIANGLES && (n == 0 || n % 3 != 0)) s_.error("indices", where + ": " + std::to_string(n) + " indices do not form triangles");
  }

  void check_skinning(const tinygltf::Primitive& p, const std::string& where, std::size_t count,
                      std::size_t nsets, int joints) {
    std::vector<Data> J, W;
    for (std::size_t s = 0; s < nsets; ++s) {
      auto j = data(p.attributes.at("JOINTS_" + std::to_string(s)));
      auto w = data(p.attributes.at("WEIGHTS_" + std::to_string(s)));
      if (!j || !w || j->n != 4 || w->n != 4) return;
      J.push_back(*j);
      W.push_back(*w);
    }
    const Accessor& w0 = m_->accessors[static_cast<std::size_t>(p.attributes.at("WEIGHTS_0"))];
    const bool normalized_int = w0.componentType != 5126;
    const double unit = w0.componentType == 5121 ? 255.0 : w0.componentType == 5123 ? 65535.0 : 1.0;
    for (std::size_t v = 0; v < count; ++v) {
      double sum = 0;
      std::set<int> nonzero;
      const std::string at = where + " vertex " + std::to_string(v);
      for (std::size_t s = 0; s < nsets; ++s)
        for (int c = 0; c < 4; ++c) {
          const double w = W[s].get(v, c);
          const int j = static_cast<int>(J[s].get(v, c));
          if (w < 0) s_.error("weights", at + ": negative weight");
          if (joints >= 0 && j >= joints) s_.error("joints", at + ": joint " + std::to_string(j) + " ≥ skin joint count " + std::to_string(joints));
          if (w != 0 && !nonzero.insert(j).second) s_.error("joints", at + ": joint " + std::to_string(j) + " has more than one non-zero weight");
          if (w == 0 && j != 0) s_.warning("joints", at + ": unused slot has joint " + std::to_string(j) + ", not 0");
          sum += w;
        }
      if (normalized_int) {
        if (sum != unit) s_.error("weights", at + ": normalized weights sum to " + std::to_string(sum) + ", not " + std::to_string(unit));
      } else if (std::abs(sum - 1) > o_.weight_sum_tolerance) {
        s_.error("weights", at + ": weights sum to " + std::to_string(sum));
      }
    }
  }

  const GltfValidatorOptions& o_;
  std::string_view bytes_;
  GltfValidation& out_;
  Sink s_;
  json raw_;
  std::string_view bin_;
  const Model* m_ = nullptr;
  bool quantized_ = false;  // KHR_mesh_quantization in extensionsUsed
  std::vector<bool> attr_, index_, ibm_, other_;  // per accessor: its uses (other_: IBMs, animation)
  std::vector<int> parent_;
  std::vector<Eigen::Matrix4d> world_;
};

}  // namespace

std::string GltfValidation::report() const {
  std::ostringstream os;
  for (const auto& e : errors) os << "error: " << e << "\n";
  for (const auto& w : warnings) os << "warning: " << w << "\n";
  return os.str();
}

GltfValidation validate_glb(std::string_view bytes, const GltfValidatorOptions& options) {
  GltfValidation out;
  Validator(options, out).run(bytes);
  return out;
}

GltfValidation validate_glb_file(const std::string& path, const GltfValidatorOptions& options) {
  std::ifstream f(path, std::ios::binary);
  if (!f) {
    GltfValidation out;
    out.errors.push_back("file: cannot open " + path);
    return out;
  }
  std::ostringstream ss;
  ss << f.rdbuf();
  return validate_glb(ss.str(), options);
}

}  // namespace autorig::gltfcheck
