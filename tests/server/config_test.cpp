#include "server/cli.h"
#include "server/config.h"

#include "tests/server/test_dirs.h"

#include <gtest/gtest.h>

#include <fstream>

namespace autorig::server {
namespace {

TEST(ConfigTest, JsonOverridesAndRejectsUnknownKeys) {
  ServerConfig config;
  ASSERT_TRUE(apply_config_json(config, R"({"max_batch_size": 16, "batch_delay_ms": 3})").ok());
  EXPECT_EQ(config.max_batch_size, 16);
  EXPECT_EQ(config.batch_delay_ms, 3);
  EXPECT_EQ(apply_config_json(config, R"({"max_bach_size": 1})").code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(apply_config_json(config, R"({"max_batch_size": "8"})").code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(apply_config_json(config, R"({"max_batch_size": 0})").code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(apply_config_json(config, "[1]").code(), absl::StatusCode::kInvalidArgument);
}

TEST(ConfigTest, HeartbeatMustBeBelowTheLeaseTimeout) {
  ServerConfig config;
  config.heartbeat_interval_ms = config.lease_timeout_ms;
  EXPECT_EQ(validate_config(config).code(), absl::StatusCode::kInvalidArgument);
}

TEST(CommandLineTest, FlagsOverrideTheConfigFile) {
  testing::TempDir dir;
  const auto file = dir.path() / "server.json";
  std::ofstream(file) << R"({"queue_depth": 5, "max_batch_size": 4})";
  auto options = parse_command_line({"--data", "/tmp/d", "--listen=127.0.0.1:0", "--max-batch-size", "12", "--config",
                                     file.string(), "--metrics", "127.0.0.1:0", "--port-file", "p"},
                                    "models");
  ASSERT_TRUE(options.ok()) << options.status();
  EXPECT_EQ(options->listen, "127.0.0.1:0");
  EXPECT_EQ(options->metrics_listen, "127.0.0.1:0");
  EXPECT_EQ(options->config.queue_depth, 5);
  EXPECT_EQ(options->config.max_batch_size, 12);
  EXPECT_EQ(options->port_file, "p");
  EXPECT_EQ(options->models_dir, "models");
}

TEST(CommandLineTest, ErrorsNameTheFlag) {
  auto missing = parse_command_line({"--listen", "x"}, "");
  EXPECT_NE(missing.status().message().find("--data"), std::string::npos);
  auto unknown = parse_command_line({"--data", "d", "--bogus", "1"}, "");
  EXPECT_NE(unknown.status().message().find("--bogus"), std::string::npos);
  auto tls = parse_command_line({"--data", "d", "--tls-cert", "c"}, "");
  EXPECT_EQ(tls.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(parse_command_line({"--help"}, "").status().code(), absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace autorig::server
