// libFuzzer target: a train config from outside (a job's config_json, rig-train --config):
// arbitrary bytes through io::parse_bounded_json (core/io/bounded_json.h) into
// train::parse_train_config (core/train/trainer.h).  A config that parses must survive its
// own serialization: to_json, parsed again (as a value, and as the text of dump()), gives
// the same JSON — else abort (a finding): what the worker hands rig-train would not be what
// it checked.
#include "core/io/bounded_json.h"
#include "core/train/trainer.h"

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>

namespace {

using nlohmann::json;

[[noreturn]] void finding(const char* what, const std::string& detail) {
  std::fprintf(stderr, "fuzz_train_config: %s: %s\n", what, detail.c_str());
  std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  autorig::io::JsonLimits limits;
  limits.max_bytes = 64 << 10;
  const absl::StatusOr<json> parsed = autorig::io::parse_bounded_json(text, "fuzz", limits);
  if (!parsed.ok()) return 0;
  const absl::StatusOr<autorig::train::TrainConfig> config = autorig::train::parse_train_config(*parsed);
  if (!config.ok()) return 0;

  const json once = autorig::train::to_json(*config);
  const absl::StatusOr<autorig::train::TrainConfig> again = autorig::train::parse_train_config(once);
  if (!again.ok()) finding("to_json of an accepted config is refused", again.status().ToString() + " for " + once.dump());
  if (const json twice = autorig::train::to_json(*again); twice != once)
    finding("to_json → parse → to_json changed the config", once.dump() + " became " + twice.dump());

  const std::string dumped = once.dump();
  const absl::StatusOr<json> reread = autorig::io::parse_bounded_json(dumped, "dump");
  if (!reread.ok()) finding("dump() of an accepted config does not parse", reread.status().ToString() + " for " + dumped);
  const absl::StatusOr<autorig::train::TrainConfig> from_text = autorig::train::parse_train_config(*reread);
  if (!from_text.ok()) finding("dump() of an accepted config is refused", from_text.status().ToString() + " for " + dumped);
  if (const json back = autorig::train::to_json(*from_text); back != once)
    finding("dump → parse → to_json changed the config", dumped + " became " + back.dump());
  return 0;
}
