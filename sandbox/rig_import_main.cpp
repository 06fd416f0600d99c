// rig-import: reads one FBX / COLLADA / PLY / STL file from stdin with assimp and writes the
// asset stream (core/mesh/asset_codec.h) to stdout, or converts the OBJ / FBX / COLLADA file
// at PATH (with its folder) to a GLB, under limits it sets on itself first.  rig-server and
// rig-worker run it for every such file (sandbox/assimp_sandbox.h); not meant for people.
//
//   rig-import FORMAT MAX_VERTICES MAX_FACES MAX_BONES MAX_DECODED_BYTES MEMORY_BYTES CPU_SECONDS SOURCE
//   rig-import --to-glb MAX_FILE_BYTES MEMORY_BYTES CPU_SECONDS PATH
//   exit 0: the asset (the GLB, sandbox::encode_packed_glb) on stdout; exit 3: "<absl status
//   code> <message>"; exit 2: bad usage
#include "core/mesh/asset_codec.h"
#include "core/mesh/assimp_gltf.h"
#include "core/mesh/import.h"
#include "sandbox/assimp_sandbox.h"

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

void limit_self(std::int64_t memory_bytes, std::int64_t cpu_seconds) {
  limit(RLIMIT_AS, static_cast<rlim_t>(memory_bytes));
  limit(RLIMIT_CPU, static_cast<rlim_t>(cpu_seconds));
  limit(RLIMIT_FSIZE, 0);  // writes no files
  limit(RLIMIT_CORE, 0);
  limit(RLIMIT_NOFILE, 16);
}

int fail(const absl::Status& status) {
  write_all(std::to_string(static_cast<int>(status.code())) + " " + std::string(status.message()));
  return 3;
}

// --to-glb MAX_FILE_BYTES MEMORY_BYTES CPU_SECONDS PATH
int to_glb(int argc, char** argv) {
  std::int64_t v[3];
  if (argc != 6) return 2;
  for (int i = 0; i < 3; ++i)
    if (!absl::SimpleAtoi(argv[i + 2], &v[i]) || v[i] <= 0) return 2;
  limit_self(v[1], v[2]);
  autorig::mesh::ImportLimits limits;
  limits.max_file_bytes = v[0];
  auto packed = autorig::mesh::assimp_to_glb(argv[5], limits);
  if (!packed.ok()) return fail(packed.status());
  return write_all(autorig::sandbox::encode_packed_glb(*packed)) ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  ::prctl(PR_SET_PDEATHSIG, SIGKILL);  // never outlive the process that started it
  if (argc > 1 && std::string(argv[1]) == "--to-glb") return to_glb(argc, argv);
  std::int64_t v[6];
  if (argc != 9) return 2;
  for (int i = 0; i < 6; ++i)
    if (!absl::SimpleAtoi(argv[i + 2], &v[i]) || v[i] <= 0) return 2;
  limit_self(v[4], v[5]);
  std::string bytes((std::istreambuf_iterator<char>(std::cin)), std::istreambuf_iterator<char>());
  autorig::mesh::ImportLimits limits;
  limits.max_vertices = v[0];
  limits.max_faces = v[1];
  limits.max_bones = v[2];
  limits.max_decoded_bytes = v[3];
  limits.max_file_bytes = static_cast<std::int64_t>(bytes.size());
  auto asset = autorig::mesh::import_asset_bytes(bytes, argv[1], limits, argv[8]);
  if (!asset.ok()) return fail(asset.status());
  return write_all(autorig::mesh::encode_asset(*asset)) ? 0 : 1;
}
