#include "server/cli.h"

#include "server/status_macros.h"

#include <absl/strings/numbers.h>
#include <absl/strings/str_cat.h>
#include <absl/strings/str_replace.h>

#include <algorithm>
#include <fstream>
#include <map>
#include <sstream>

namespace autorig::server {

std::string usage() {
  std::string text =
      "usage: rig-server --data DIR [--listen HOST:PORT] [--metrics HOST:PORT] [--tokens FILE]\n"
      "                  [--worker-tokens FILE] [--tls-cert FILE --tls-key FILE] [--config FILE]\n"
      "                  [--models-dir DIR] [--port-file FILE] [--metrics-port-file FILE]\n"
      "                  [--log-level trace|debug|info|warn|error] [--seed N] [--allow-open] [--<limit> N ...]\n"
      "  --allow-open: serve without tokens on a non-loopback address (anyone who reaches it can\n"
      "                drive the workers)\n"
      "limits (defaults; docs/server.md):\n";
  const ServerConfig defaults;
  for (const std::string& key : config_keys())
    absl::StrAppend(&text, "  --", absl::StrReplaceAll(key, {{"_", "-"}}), " N  (", config_value(defaults, key), ")\n");
  return text;
}

absl::StatusOr<ServerOptions> parse_command_line(const std::vector<std::string>& args,
                                                 const std::string& default_models_dir) {
  ServerOptions options;
  options.models_dir = default_models_dir;
  std::map<std::string, std::string> limits;  // applied after the config file
  std::string config_file;
  for (std::size_t i = 0; i < args.size(); ++i) {
    std::string flag = args[i];
    if (flag == "--help" || flag == "-h") return absl::NotFoundError(usage());
    if (flag == "--allow-open") {
      options.allow_open = true;
      continue;
    }
    if (flag.rfind("--", 0) != 0) return absl::InvalidArgumentError(absl::StrCat("unexpected argument '", flag, "'"));
    std::string value;
    if (const auto eq = flag.find('='); eq != std::string::npos) {
      value = flag.substr(eq + 1);
      flag = flag.substr(0, eq);
    } else {
      if (i + 1 >= args.size()) return absl::InvalidArgumentError(absl::StrCat(flag, " needs a value"));
      value = args[++i];
    }
    const std::string name = flag.substr(2);
    if (name == "listen") options.listen = value;
    else if (name == "metrics") options.metrics_listen = value;
    else if (name == "data") options.data_dir = value;
    else if (name == "models-dir") options.models_dir = value;
    else if (name == "tokens") options.tokens_file = value;
    else if (name == "worker-tokens") options.worker_tokens_file = value;
    else if (name == "tls-cert") options.tls_cert_file = value;
    else if (name == "tls-key") options.tls_key_file = value;
    else if (name == "config") config_file = value;
    else if (name == "port-file") options.port_file = value;
    else if (name == "metrics-port-file") options.metrics_port_file = value;
    else if (name == "log-level") options.log_level = value;
    else if (name == "seed") {
      if (!absl::SimpleAtoi(value, &options.seed)) return absl::InvalidArgumentError("--seed: not a number");
    } else {
      limits[absl::StrReplaceAll(name, {{"-", "_"}})] = value;
    }
  }
  if (!config_file.empty()) {
    std::ifstream in(config_file);
    if (!in) return absl::InvalidArgumentError(absl::StrCat("--config: cannot read ", config_file));
    std::ostringstream text;
    text << in.rdbuf();
    if (absl::Status s = apply_config_json(options.config, text.str()); !s.ok())
      return absl::InvalidArgumentError(absl::StrCat("--config ", config_file, ": ", s.message()));
  }
  for (const auto& [key, value] : limits) {
    const auto& keys = config_keys();
    if (std::find(keys.begin(), keys.end(), key) == keys.end())
      return absl::InvalidArgumentError(
          absl::StrCat("unknown flag --", absl::StrReplaceAll(key, {{"_", "-"}}), " (see --help)"));
    if (absl::Status s = set_config_value(options.config, key, value); !s.ok())
      return absl::InvalidArgumentError(absl::StrCat("--", absl::StrReplaceAll(key, {{"_", "-"}}), ": ", s.message()));
  }
  if (options.data_dir.empty()) return absl::InvalidArgumentError("--data DIR is required");
  if (options.tls_cert_file.empty() != options.tls_key_file.empty())
    return absl::InvalidArgumentError("--tls-cert and --tls-key go together");
  AR_RETURN_IF_ERROR(validate_config(options.config));
  return options;
}

}  // namespace autorig::server
