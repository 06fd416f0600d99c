#include "server/config.h"

#include "core/io/bounded_json.h"

#include <nlohmann/json.hpp>

#include <absl/strings/numbers.h>
#include <absl/strings/str_cat.h>

#include <array>
#include <limits>

namespace autorig::server {
namespace {

struct Field {
  const char* key;
  std::int64_t ServerConfig::*member;
  std::int64_t min;
  std::int64_t max;
};

constexpr std::int64_t kMax = std::numeric_limits<std::int64_t>::max();

constexpr std::array kFields = {
    Field{"max_vertices", &ServerConfig::max_vertices, 3, 100'000'000},
    Field{"max_faces", &ServerConfig::max_faces, 0, 200'000'000},
    Field{"max_bones", &ServerConfig::max_bones, 0, 1'000'000},
    Field{"max_message_bytes", &ServerConfig::max_message_bytes, 1 << 16, (2ll << 30) - 1},
    Field{"grpc_memory_bytes", &ServerConfig::grpc_memory_bytes, 1 << 24, kMax},
    Field{"max_streams_per_connection", &ServerConfig::max_streams_per_connection, 1, 1 << 20},
    Field{"keepalive_time_ms", &ServerConfig::keepalive_time_ms, 1000, 86'400'000},
    Field{"keepalive_timeout_ms", &ServerConfig::keepalive_timeout_ms, 100, 86'400'000},
    Field{"max_decoded_bytes", &ServerConfig::max_decoded_bytes, 1 << 16, kMax},
    Field{"import_timeout_ms", &ServerConfig::import_timeout_ms, 100, 3'600'000},
    Field{"import_memory_bytes", &ServerConfig::import_memory_bytes, 64ll << 20, kMax},
    Field{"sample_points", &ServerConfig::sample_points, 1, 1 << 20},
    Field{"queue_depth", &ServerConfig::queue_depth, 1, 1'000'000},
    Field{"max_batch_size", &ServerConfig::max_batch_size, 1, 4096},
    Field{"batch_delay_ms", &ServerConfig::batch_delay_ms, 0, 60'000},
    Field{"predict_timeout_ms", &ServerConfig::predict_timeout_ms, 1, 86'400'000},
    Field{"decode_threads", &ServerConfig::decode_threads, 1, 256},
    Field{"decode_queue_depth", &ServerConfig::decode_queue_depth, 1, 1'000'000},
    Field{"decode_queue_bytes", &ServerConfig::decode_queue_bytes, 1 << 16, kMax},
    Field{"max_watchers_per_job", &ServerConfig::max_watchers_per_job, 1, 1'000'000},
    Field{"max_watchers", &ServerConfig::max_watchers, 1, 10'000'000},
    Field{"max_watchers_per_peer", &ServerConfig::max_watchers_per_peer, 1, 10'000'000},
    Field{"max_watch_ms", &ServerConfig::max_watch_ms, 10, 7 * 86'400'000ll},
    Field{"lease_timeout_ms", &ServerConfig::lease_timeout_ms, 10, 86'400'000},
    Field{"heartbeat_interval_ms", &ServerConfig::heartbeat_interval_ms, 1, 86'400'000},
    Field{"max_attempts", &ServerConfig::max_attempts, 1, 1000},
    Field{"max_job_runtime_ms", &ServerConfig::max_job_runtime_ms, 0, kMax},
    Field{"max_pull_wait_ms", &ServerConfig::max_pull_wait_ms, 0, 30'000},
    Field{"max_upload_bytes", &ServerConfig::max_upload_bytes, 1, kMax},
    Field{"chunk_bytes", &ServerConfig::chunk_bytes, 1024, 1ll << 30},
    Field{"upload_idle_timeout_ms", &ServerConfig::upload_idle_timeout_ms, 10, 86'400'000},
    Field{"max_stored_bytes", &ServerConfig::max_stored_bytes, 0, kMax},
    Field{"retention_age_ms", &ServerConfig::retention_age_ms, 0, kMax},
    Field{"retention_bytes", &ServerConfig::retention_bytes, 0, kMax},
    Field{"retention_interval_ms", &ServerConfig::retention_interval_ms, 10, 86'400'000},
    Field{"drain_timeout_ms", &ServerConfig::drain_timeout_ms, 0, 3'600'000},
    Field{"shutdown_grace_ms", &ServerConfig::shutdown_grace_ms, 0, 3'600'000},
};

const Field* find_field(std::string_view key) {
  for (const Field& f : kFields)
    if (key == f.key) return &f;
  return nullptr;
}

absl::Status set_checked(ServerConfig& config, const Field& f, std::int64_t v) {
  if (v < f.min || v > f.max)
    return absl::InvalidArgumentError(
        absl::StrCat("config ", f.key, " = ", v, " is outside [", f.min, ", ", f.max, "]"));
  config.*f.member = v;
  return absl::OkStatus();
}

absl::Status unknown_key(const std::string& key) {
  std::string known;
  for (const Field& f : kFields) absl::StrAppend(&known, known.empty() ? "" : ", ", f.key);
  return absl::InvalidArgumentError(absl::StrCat("unknown config key '", key, "' (known: ", known, ")"));
}

}  // namespace

const std::vector<std::string>& config_keys() {
  static const std::vector<std::string> keys = [] {
    std::vector<std::string> k;
    for (const Field& f : kFields) k.emplace_back(f.key);
    return k;
  }();
  return keys;
}

absl::Status set_config_value(ServerConfig& config, std::string_view key, std::string_view value) {
  const Field* f = find_field(key);
  if (f == nullptr) return unknown_key(std::string(key));
  std::int64_t v = 0;
  if (!absl::SimpleAtoi(absl::string_view(value.data(), value.size()), &v))
    return absl::InvalidArgumentError(
        absl::StrCat("config ", std::string(key), ": '", std::string(value), "' is not an integer"));
  return set_checked(config, *f, v);
}

absl::Status apply_config_json(ServerConfig& config, std::string_view json_text) {
  const absl::StatusOr<nlohmann::json> parsed = io::parse_bounded_json(json_text, "config file");
  if (!parsed.ok()) return parsed.status();
  const nlohmann::json& json = *parsed;
  if (!json.is_object()) return absl::InvalidArgumentError("config file: not a JSON object");
  for (const auto& [key, value] : json.items()) {
    const Field* f = find_field(key);
    if (f == nullptr) return unknown_key(key);
    if (!value.is_number_integer())
      return absl::InvalidArgumentError(absl::StrCat("config ", key, ": must be an integer"));
    if (absl::Status s = set_checked(config, *f, value.get<std::int64_t>()); !s.ok()) return s;
  }
  return absl::OkStatus();
}

absl::Status validate_config(const ServerConfig& c) {
  if (c.heartbeat_interval_ms >= c.lease_timeout_ms)
    return absl::InvalidArgumentError(absl::StrCat("heartbeat_interval_ms (", c.heartbeat_interval_ms,
                                                   ") must be below lease_timeout_ms (", c.lease_timeout_ms, ")"));
  if (c.chunk_bytes + 4096 > c.max_message_bytes)
    return absl::InvalidArgumentError(absl::StrCat("chunk_bytes (", c.chunk_bytes,
                                                   ") must leave room below max_message_bytes (",
                                                   c.max_message_bytes, ")"));
  return absl::OkStatus();
}

std::int64_t config_value(const ServerConfig& config, std::string_view key) {
  const Field* f = find_field(key);
  return f == nullptr ? 0 : config.*f->member;
}

std::string config_to_json(const ServerConfig& config) {
  nlohmann::json json = nlohmann::json::object();
  for (const Field& f : kFields) json[f.key] = config.*f.member;
  return json.dump();
}

}  // namespace autorig::server
