// rig-import: reads one FBX / COLLADA / PLY / STL file from stdin with assimp and writes the
// asset stream (core/mesh/asset_codec.h) to stdout, under limits it sets on itself first.
// rig-server runs it for every such request (server/assimp_sandbox.h); not meant for people.
//
//   rig-import FORMAT MAX_VERTICES MAX_FACES MAX_BONES MAX_DECODED_BYTES MEMORY_BYTES CPU_SECONDS SOURCE
//   exit 0: the asset on stdout; exit 3: "<absl status code> <message>"; exit 2: bad usage
#include "core/mesh/asset_codec.h"
#include "core/mesh/import.h"

#include <absl/strings/numbers.h>

#include <signal.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <unistd.h>

#include <cstdio>
#include <iostream>
#include <iterator>
#include <string>

namespace {

void limit(int resource, rlim_t value) {
  const rlimit l{value, value};
  ::setrlimit(resource, &l);
}

bool write_all(const std::string& s) {
  std::size_t at = 0;
  while (at < s.size()) {
    const ssize_t n = ::write(STDOUT_FILENO, s.data() + at, s.size() - at);
    if (n <= 0) return false;
    at += static_cast<std::size_t>(n);
  }
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  ::prctl(PR_SET_PDEATHSIG, SIGKILL);  // never outlive the server
  std::int64_t v[6];
  if (argc != 9) return 2;
  for (int i = 0; i < 6; ++i)
    if (!absl::SimpleAtoi(argv[i + 2], &v[i]) || v[i] <= 0) return 2;
  limit(RLIMIT_AS, static_cast<rlim_t>(v[4]));
  limit(RLIMIT_CPU, static_cast<rlim_t>(v[5]));
  limit(RLIMIT_FSIZE, 0);  // writes no files
  limit(RLIMIT_CORE, 0);
  limit(RLIMIT_NOFILE, 16);
  std::string bytes((std::istreambuf_iterator<char>(std::cin)), std::istreambuf_iterator<char>());
  autorig::mesh::ImportLimits limits;
  limits.max_vertices = v[0];
  limits.max_faces = v[1];
  limits.max_bones = v[2];
  limits.max_decoded_bytes = v[3];
  limits.max_file_bytes = static_cast<std::int64_t>(bytes.size());
  auto asset = autorig::mesh::import_asset_bytes(bytes, argv[1], limits, argv[8]);
  if (!asset.ok()) {
    write_all(std::to_string(static_cast<int>(asset.status().code())) + " " + std::string(asset.status().message()));
    return 3;
  }
  return write_all(autorig::mesh::encode_asset(*asset)) ? 0 : 1;
}
