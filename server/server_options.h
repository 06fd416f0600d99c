// How rig-server is started: addresses, files, the limits (config.h).  Filled from the
// command line by cli.h, or directly by tests.
#pragma once

#include "server/config.h"

#include <cstdint>
#include <filesystem>
#include <string>

namespace autorig::server {

struct ServerOptions {
  std::string listen = "127.0.0.1:50051";  // host:port; port 0 picks a free one
  std::string metrics_listen;               // Prometheus /metrics host:port; empty = off
  std::filesystem::path data_dir;           // required: autorig.db, artifacts/, tmp/
  std::filesystem::path models_dir;         // <name>.ckpt files behind builtin:<name>; may be empty
  std::string import_helper;                // rig-import; empty = next to rig-server (assimp_sandbox.h)
  std::string tokens_file;                  // RigService calls that change state
  std::string worker_tokens_file;           // WorkerService; required with tokens_file (a separate credential)
  std::string tls_cert_file, tls_key_file;  // both or neither
  std::string port_file, metrics_port_file; // written with the chosen port once listening
  std::string log_level = "info";
  std::uint64_t seed = 0;                   // ids; 0 = from the OS
  // Without tokens anyone who reaches the port can drive the workers (read every caller's
  // meshes, answer for them): a tokenless server listens on loopback only, unless this is set.
  bool allow_open = false;
  ServerConfig config;
};

}  // namespace autorig::server
