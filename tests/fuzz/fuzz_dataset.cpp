// libFuzzer target: the dataset unpacker of training jobs (worker/train_job.h), which writes
// an uploaded artifact into the job's directory: a zip archive member by member (zip reader,
// inflate, CRC, name flattening and clash numbering), or any other file as itself.  The first
// byte picks the artifact's name (so both paths and the name rules are reached), the rest is
// the artifact.  Each input is unpacked into a fresh directory, removed afterwards, with
// small limits so a lying archive cannot fill the disk or the RSS limit.
//
// Beyond "no crash": nothing may appear beside that directory (a ".." that got through), it
// holds only regular files, and their number is the count returned — else abort (a finding).
#include "worker/train_job.h"

#include <stdlib.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <string_view>

namespace fs = std::filesystem;

namespace {

[[noreturn]] void finding(const std::string& what) {
  std::fprintf(stderr, "fuzz_dataset: %s\n", what.c_str());
  std::abort();
}

// Where the per-input directories go: /dev/shm when there is one (memory; on the disk,
// beside a training run, the target ran 50 times slower), else TMPDIR or /tmp.
const fs::path& scratch_base() {
  static const fs::path base = [] {
    std::error_code ec;
    if (fs::is_directory("/dev/shm", ec) && ::access("/dev/shm", W_OK) == 0) return fs::path("/dev/shm");
    return fs::temp_directory_path();
  }();
  return base;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const char* const kNames[] = {"dataset.zip", "chars.npz", "upload", "hero.glb", "SET.ZIP", "../up/x.obj", ".hidden"};
  if (size == 0) return 0;
  const std::string name = kNames[data[0] % (sizeof kNames / sizeof kNames[0])];
  const std::string_view bytes(reinterpret_cast<const char*>(data) + 1, size - 1);
  autorig::worker::UnpackLimits limits;
  limits.max_total_bytes = 1 << 20;
  limits.max_members = 64;
  // A fresh directory for this input (mkdtemp: private, and no other run's), removed after.
  std::string root_name = (scratch_base() / "fuzz_dataset.XXXXXX").string();
  if (::mkdtemp(root_name.data()) == nullptr) finding("mkdtemp in " + scratch_base().string() + " failed");
  const fs::path root = root_name, out = root / "data";
  const absl::StatusOr<int> written = autorig::worker::unpack_dataset(bytes, name, out.string(), limits);

  std::error_code ec;
  for (const auto& e : fs::directory_iterator(root, ec))
    if (e.path().filename() != "data") finding("wrote outside the data directory: " + e.path().string());
  if (written.ok()) {
    int files = 0;
    for (const auto& e : fs::directory_iterator(out, ec)) {
      if (!e.is_regular_file()) finding("not a regular file: " + e.path().string());
      ++files;
    }
    if (files != *written)
      finding("unpack_dataset reports " + std::to_string(*written) + " files, the directory holds " +
              std::to_string(files));
  }
  fs::remove_all(root, ec);
  return 0;
}
