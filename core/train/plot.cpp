#include "core/train/plot.h"

#include <nlohmann/json.hpp>

namespace autorig::train {
namespace {

void add(Curves& c, const std::string& name, double step, const nlohmann::json& v) {
  if (!v.is_number()) return;  // null: a non-finite value
  auto& s = c.series[name];
  while (!s.empty() && s.back().first >= step) s.pop_back();  // redone after a resume
  s.emplace_back(step, v.get<double>());
}

void add_all(Curves& c, const std::string& prefix, double step, const nlohmann::json& obj) {
  if (!obj.is_object()) return;
  for (const auto& [k, v] : obj.items()) add(c, prefix + k, step, v);
}

}  // namespace

Curves read_curves(std::string_view jsonl) {
  Curves c;
  std::size_t at = 0;
  while (at < jsonl.size()) {
    std::size_t end = jsonl.find('\n', at);
    if (end == std::string_view::npos) end = jsonl.size();
    const std::string_view line = jsonl.substr(at, end - at);
    at = end + 1;
    if (line.find_first_not_of(" \t\r") == std::string_view::npos) continue;
    const auto j = nlohmann::json::parse(line, nullptr, false);
    if (!j.is_object() || !j.contains("event")) {
      ++c.bad_lines;
      continue;
    }
    if (!j.contains("step") || !j["step"].is_number()) continue;  // warnings
    const double step = j["step"].get<double>();
    const std::string event = j["event"].is_string() ? j["event"].get<std::string>() : "";
    if (event == "step") add_all(c, "train/", step, j.value("values", nlohmann::json()));
    if (event == "epoch") {
      add_all(c, "epoch/train/", step, j.value("train", nlohmann::json()));
      add_all(c, "validation/", step, j.value("validation", nlohmann::json()));
    }
  }
  return c;
}

}  // namespace autorig::train
