#include "core/models/model_config.h"

#include "core/io/bounded_json.h"

#include <nlohmann/json.hpp>

#include <stdexcept>
#include <string>

namespace autorig::models {
namespace {

// One table of fields drives both directions, so a new field cannot be half-serialized.
template <class Config, class Visitor>
void visit_fields(Config& c, Visitor&& v) {
  v("model", c.model);
  v("num_joints", c.num_joints);
  v("seed", c.seed);
  v("embed", c.embed);
  v("fuse", c.fuse);
  v("hidden1", c.hidden1);
  v("hidden2", c.hidden2);
  v("feat", c.feat);
  v("mlp_hidden", c.mlp_hidden);
  v("dropout", c.dropout);
  v("stem", c.stem);
  v("local1", c.local1);
  v("local2", c.local2);
  v("npoint1", c.npoint1);
  v("npoint2", c.npoint2);
  v("nsample", c.nsample);
  v("heads", c.heads);
  v("head_hidden", c.head_hidden);
  v("attn_dropout", c.attn_dropout);
  v("skin_feat", c.skin_feat);
  v("skin_hidden", c.skin_hidden);
  v("interp_k", c.interp_k);
}

void check_positive(const char* key, double value) {
  if (!(value > 0)) throw std::invalid_argument(std::string("model config: ") + key + " must be > 0");
}

}  // namespace

void to_json(nlohmann::json& j, const ModelConfig& c) {
  j = nlohmann::json::object();
  visit_fields(c, [&j](const char* key, const auto& value) { j[key] = value; });
}

void from_json(const nlohmann::json& j, ModelConfig& c) {
  if (!j.is_object()) throw std::invalid_argument("model config: expected a JSON object");
  std::size_t known = 0;
  visit_fields(c, [&](const char* key, auto& value) {
    const auto it = j.find(key);
    if (it == j.end()) return;
    ++known;
    bool fits = false;
    try {
      fits = io::get_exact(*it, value);  // not get_to: it casts 1e300 into an int (undefined)
    } catch (const nlohmann::json::exception& e) {
      throw std::invalid_argument(std::string("model config: bad value for ") + key + ": " + e.what());
    }
    if (!fits)
      throw std::invalid_argument(std::string("model config: bad value for ") + key + ": " + it->dump() +
                                  " does not fit its type");
  });
  if (known != j.size()) {
    ModelConfig probe;
    for (const auto& item : j.items()) {
      const std::string& key = item.key();  // a named variable: clang 14 cannot capture bindings
      bool found = false;
      visit_fields(probe, [&](const char* k, auto&) { found = found || key == k; });
      if (!found) throw std::invalid_argument("model config: unknown key \"" + key + "\"");
    }
  }
  visit_fields(c, [](const char* key, const auto& value) {
    using V = std::decay_t<decltype(value)>;
    if constexpr (std::is_same_v<V, int>) check_positive(key, value);
  });
  if (c.dropout < 0 || c.dropout >= 1 || c.attn_dropout < 0 || c.attn_dropout >= 1)
    throw std::invalid_argument("model config: dropout must be in [0, 1)");
  if (c.npoint2 > c.npoint1) throw std::invalid_argument("model config: npoint2 > npoint1");
  if (c.nsample > c.npoint2) throw std::invalid_argument("model config: nsample > npoint2");
}

}  // namespace autorig::models
