// rig-server's command line:
//   rig-server --listen ADDR --metrics ADDR --data DIR [--tokens FILE] [--worker-tokens FILE]
//              [--tls-cert F --tls-key F] [--config F] [--models-dir DIR] [--port-file F]
//              [--metrics-port-file F] [--log-level L] [--seed N] [--<config key> N …]
// Config keys (config.h) are also flags with dashes: --max-batch-size 16.  A --config
// file is applied first, flags after it, whatever their order.
#pragma once

#include "server/server_options.h"

#include <absl/status/statusor.h>

#include <string>
#include <vector>

namespace autorig::server {

// InvalidArgument naming the flag; a NotFound status with the usage text for --help.
absl::StatusOr<ServerOptions> parse_command_line(const std::vector<std::string>& args,
                                                 const std::string& default_models_dir);

std::string usage();

}  // namespace autorig::server
