// libFuzzer target: the checkpoint loader (core/nn/checkpoint.h), which reads checkpoints a
// training job's worker uploads and models a server loads.  The input is the header JSON, a
// 0 byte, then the data blocks; the preamble and its header CRC are made here, so mutations
// reach the header and block parsing instead of stopping at the CRC (block CRCs stay the
// fuzzer's to get right, or not).  The file is a memfd, read through /proc/self/fd.
#include "core/nn/checkpoint.h"

#include <sys/mman.h>
#include <unistd.h>
#include <zlib.h>

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>

namespace {

void put(std::string& s, std::size_t at, std::uint64_t v, int bytes) {
  for (int i = 0; i < bytes; ++i) s[at + static_cast<std::size_t>(i)] = static_cast<char>((v >> (8 * i)) & 0xFF);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const int fd = ::memfd_create("fuzz-checkpoint", 0);
  static const std::string path = "/proc/self/fd/" + std::to_string(fd);
  const void* zero = std::memchr(data, 0, size);
  const std::size_t header_len = zero ? static_cast<std::size_t>(static_cast<const std::uint8_t*>(zero) - data) : size;
  std::string file(24, '\0');
  std::memcpy(file.data(), autorig::nn::kCheckpointMagic, 8);
  put(file, 8, autorig::nn::kCheckpointVersion, 4);
  put(file, 12, header_len, 8);
  file.append(reinterpret_cast<const char*>(data), header_len);
  std::uint32_t crc = static_cast<std::uint32_t>(crc32_z(0, reinterpret_cast<const Bytef*>(file.data() + 8), 12));
  crc = static_cast<std::uint32_t>(crc32_z(crc, reinterpret_cast<const Bytef*>(data), header_len));
  put(file, 20, crc, 4);
  if (zero != nullptr) file.append(reinterpret_cast<const char*>(data) + header_len + 1, size - header_len - 1);
  if (::ftruncate(fd, 0) != 0 || ::pwrite(fd, file.data(), file.size(), 0) != static_cast<ssize_t>(file.size())) return 0;
  (void)autorig::nn::load_checkpoint(path);
  return 0;
}
