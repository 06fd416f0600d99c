#include "core/nn/checkpoint.h"

#include "core/io/bounded_json.h"

#include <absl/strings/str_cat.h>
#include <absl/strings/string_view.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <atomic>
#include <bit>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <string_view>
#include <system_error>
#include <tuple>
#include <unordered_map>
#include <utility>

namespace autorig::nn {

// Data blocks are the host's float bytes; the format is little-endian.
static_assert(std::endian::native == std::endian::little, "checkpoint I/O assumes little-endian");
static_assert(sizeof(float) == 4 && std::numeric_limits<float>::is_iec559);

namespace {

constexpr std::size_t kPreambleSize = 24;  // magic 8, version 4, header length 8, header CRC 4

using json = nlohmann::json;

// ---------------------------------------------------------------------------------- errors

absl::Status errno_status(int err, absl::string_view what, const std::string& path) {
  const std::string msg =
      absl::StrCat(what, " ", path, ": ", std::error_code(err, std::generic_category()).message());
  switch (err) {
    case ENOENT:
    case ENOTDIR: return absl::NotFoundError(msg);
    case EACCES:
    case EPERM:
    case EROFS: return absl::PermissionDeniedError(msg);
    case ENOSPC:
    case EDQUOT: return absl::ResourceExhaustedError(msg);
    default: return absl::InternalError(msg);
  }
}

absl::Status data_loss(const std::string& path, absl::string_view what) {
  return absl::DataLossError(absl::StrCat("checkpoint ", path, ": ", what));
}

// ------------------------------------------------------------------------------- raw I/O

class Fd {
 public:
  explicit Fd(int fd) : fd_(fd) {}
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  ~Fd() { close(); }
  int get() const { return fd_; }
  int close() {  // returns ::close's result once, 0 afterwards
    if (fd_ < 0) return 0;
    const int r = ::close(fd_);
    fd_ = -1;
    return r;
  }

 private:
  int fd_;
};

absl::Status write_all(int fd, const void* data, std::size_t n, const std::string& path) {
  const char* p = static_cast<const char*>(data);
  while (n > 0) {
    const ssize_t w = ::write(fd, p, n);
    if (w < 0) {
      if (errno == EINTR) continue;
      return errno_status(errno, "write", path);
    }
    p += w;
    n -= static_cast<std::size_t>(w);
  }
  return absl::OkStatus();
}

// Reads exactly n bytes at offset; a short file is DataLoss (it shrank since fstat).
absl::Status read_at(int fd, void* data, std::size_t n, std::uint64_t offset, const std::string& path) {
  char* p = static_cast<char*>(data);
  while (n > 0) {
    const ssize_t r = ::pread(fd, p, n, static_cast<off_t>(offset));
    if (r < 0) {
      if (errno == EINTR) continue;
      return errno_status(errno, "read", path);
    }
    if (r == 0) return data_loss(path, "truncated (file ended while reading)");
    p += r;
    n -= static_cast<std::size_t>(r);
    offset += static_cast<std::uint64_t>(r);
  }
  return absl::OkStatus();
}

std::uint32_t crc32_of(const void* data, std::size_t n, std::uint32_t crc = 0) {
  return static_cast<std::uint32_t>(
      crc32_z(crc, static_cast<const Bytef*>(data), static_cast<z_size_t>(n)));
}

void put_u32(unsigned char* p, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<unsigned char>(v >> (8 * i));
}
void put_u64(unsigned char* p, std::uint64_t v) {
  for (int i = 0; i < 8; ++i) p[i] = static_cast<unsigned char>(v >> (8 * i));
}
std::uint32_t get_u32(const unsigned char* p) {
  std::uint32_t v = 0;
  for (int i = 0; i < 4; ++i) v |= static_cast<std::uint32_t>(p[i]) << (8 * i);
  return v;
}
std::uint64_t get_u64(const unsigned char* p) {
  std::uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v |= static_cast<std::uint64_t>(p[i]) << (8 * i);
  return v;
}

// --------------------------------------------------------------------------- layout names

constexpr const char* kBlockParams = "params";
constexpr const char* kBlockBuffers = "buffers";
constexpr const char* kBlockM = "optimizer.m";
constexpr const char* kBlockV = "optimizer.v";

const char* dtype_name(StorageDtype d) { return d == StorageDtype::kFloat16 ? "float16" : "float32"; }
std::size_t dtype_bytes(StorageDtype d) { return d == StorageDtype::kFloat16 ? 2 : 4; }

std::string hex64(std::uint64_t v) {
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(v));
  return buf;
}

std::string shape_str(Index rows, Index cols) { return absl::StrCat(rows, "x", cols); }

// ------------------------------------------------------------------------------ validation

absl::Status check_tensor_list(const std::vector<CheckpointTensor>& list, std::size_t n_values,
                               absl::string_view kind) {
  std::size_t total = 0;
  for (const CheckpointTensor& t : list) {
    if (t.name.empty()) return absl::InvalidArgumentError(absl::StrCat("checkpoint: empty ", kind, " name"));
    if (t.rows <= 0 || t.cols <= 0)
      return absl::InvalidArgumentError(
          absl::StrCat("checkpoint: ", kind, " \"", t.name, "\" has shape ", shape_str(t.rows, t.cols)));
    total += static_cast<std::size_t>(t.size());
  }
  if (total != n_values)
    return absl::InvalidArgumentError(absl::StrCat("checkpoint: ", kind, " tensors hold ", total,
                                                   " elements but ", n_values, " values were given"));
  return absl::OkStatus();
}

absl::Status check_for_save(const CheckpointData& d) {
  if (absl::Status s = check_tensor_list(d.params, d.param_values.size(), "parameter"); !s.ok()) return s;
  if (absl::Status s = check_tensor_list(d.buffers, d.buffer_values.size(), "buffer"); !s.ok()) return s;
  std::unordered_map<std::string_view, int> seen;
  for (const auto* list : {&d.params, &d.buffers})
    for (const CheckpointTensor& t : *list)
      if (!seen.emplace(t.name, 0).second)
        return absl::InvalidArgumentError(absl::StrCat("checkpoint: duplicate tensor name \"", t.name, "\""));
  if (!d.model_config.is_object())
    return absl::InvalidArgumentError("checkpoint: model_config must be a JSON object");
  if (!d.metrics.is_object()) return absl::InvalidArgumentError("checkpoint: metrics must be a JSON object");
  if (d.epoch < 0 || d.global_step < 0)
    return absl::InvalidArgumentError("checkpoint: negative epoch or global_step");
  const CheckpointOptimizer& o = d.optimizer;
  if (o.m.size() != o.v.size())
    return absl::InvalidArgumentError("checkpoint: optimizer m and v differ in size");
  if (o.name.empty() && !o.m.empty())
    return absl::InvalidArgumentError("checkpoint: optimizer state without an optimizer name");
  if (!o.m.empty() && o.m.size() != d.param_values.size())
    return absl::InvalidArgumentError(absl::StrCat("checkpoint: optimizer state has ", o.m.size(),
                                                   " elements, parameters ", d.param_values.size()));
  if (o.step < 0) return absl::InvalidArgumentError("checkpoint: negative optimizer step");
  if (!o.hyperparameters.is_object())
    return absl::InvalidArgumentError("checkpoint: optimizer hyperparameters must be a JSON object");
  return absl::OkStatus();
}

json tensor_list_json(const std::vector<CheckpointTensor>& list, StorageDtype dtype) {
  json a = json::array();
  for (const CheckpointTensor& t : list)
    a.push_back({{"name", t.name}, {"rows", t.rows}, {"cols", t.cols}, {"dtype", dtype_name(dtype)}});
  return a;
}

struct BlockOut {
  const char* name;
  StorageDtype dtype;
  const void* data;
  std::size_t count;
  std::size_t bytes() const { return count * dtype_bytes(dtype); }
};

}  // namespace

// ---------------------------------------------------------------------------------- float16

std::uint16_t float_to_half(float f) {
  const std::uint32_t x = std::bit_cast<std::uint32_t>(f);
  const auto sign = static_cast<std::uint16_t>((x >> 16) & 0x8000u);
  const std::uint32_t ax = x & 0x7fffffffu;
  if (ax >= 0x7f800000u)  // inf, or NaN (kept quiet, top payload bits kept)
    return static_cast<std::uint16_t>(sign | 0x7c00u | (ax > 0x7f800000u ? 0x200u | ((ax >> 13) & 0x3ffu) : 0u));
  if (ax >= 0x477ff000u) return static_cast<std::uint16_t>(sign | 0x7c00u);  // ≥ 65520 rounds to inf
  const std::uint32_t exp = ax >> 23;
  const std::uint32_t mant = ax & 0x7fffffu;
  std::uint32_t q, r, half, shift;
  if (exp >= 113) {  // normal half: drop 13 mantissa bits; a carry rolls into the exponent
    shift = 13;
    q = ((exp - 112) << 10) | (mant >> 13);
    r = mant & 0x1fffu;
  } else {  // subnormal half (or zero): value / 2^-24 = (1.mant · 2^23) >> (126 − exp)
    shift = 126 - exp;
    if (shift > 24) return sign;  // below 2^-25: rounds to ±0
    const std::uint32_t full = mant | 0x800000u;
    q = full >> shift;
    r = full & ((1u << shift) - 1u);
  }
  half = 1u << (shift - 1);
  if (r > half || (r == half && (q & 1u))) ++q;
  return static_cast<std::uint16_t>(sign | q);
}

float half_to_float(std::uint16_t h) {
  const std::uint32_t sign = static_cast<std::uint32_t>(h & 0x8000u) << 16;
  const std::uint32_t exp = (h >> 10) & 0x1fu;
  std::uint32_t mant = h & 0x3ffu;
  std::uint32_t bits;
  if (exp == 0x1f) {
    bits = sign | 0x7f800000u | (mant << 13);
  } else if (exp != 0) {
    bits = sign | ((exp + 112) << 23) | (mant << 13);
  } else if (mant == 0) {
    bits = sign;
  } else {  // subnormal: normalize
    std::uint32_t e = 113;
    while ((mant & 0x400u) == 0) {
      mant <<= 1;
      --e;
    }
    bits = sign | (e << 23) | ((mant & 0x3ffu) << 13);
  }
  return std::bit_cast<float>(bits);
}

// ------------------------------------------------------------------------------------- save

absl::Status save_checkpoint(const std::string& path, const CheckpointData& d) {
  if (absl::Status s = check_for_save(d); !s.ok()) return s;
  const bool f16 = d.param_storage == StorageDtype::kFloat16;

  std::vector<std::uint16_t> half(f16 ? d.param_values.size() : 0);
  if (f16) {
    for (std::size_t i = 0; i < half.size(); ++i) {
      const float x = d.param_values[i];
      half[i] = float_to_half(x);
      if (std::isfinite(x) && (half[i] & 0x7c00u) == 0x7c00u)
        return absl::InvalidArgumentError(
            absl::StrCat("checkpoint: parameter value ", x, " at element ", i, " overflows float16"));
    }
  }
  const bool with_state = !f16 && !d.optimizer.m.empty();  // float16 files omit optimizer state

  std::vector<BlockOut> blocks;
  if (f16)
    blocks.push_back({kBlockParams, StorageDtype::kFloat16, half.data(), half.size()});
  else
    blocks.push_back({kBlockParams, StorageDtype::kFloat32, d.param_values.data(), d.param_values.size()});
  blocks.push_back({kBlockBuffers, StorageDtype::kFloat32, d.buffer_values.data(), d.buffer_values.size()});
  if (with_state) {
    blocks.push_back({kBlockM, StorageDtype::kFloat32, d.optimizer.m.data(), d.optimizer.m.size()});
    blocks.push_back({kBlockV, StorageDtype::kFloat32, d.optimizer.v.data(), d.optimizer.v.size()});
  }

  std::string header;
  try {
    json h;
    h["model_config"] = d.model_config;
    h["params"] = tensor_list_json(d.params, d.param_storage);
    h["buffers"] = tensor_list_json(d.buffers, StorageDtype::kFloat32);
    if (d.optimizer.name.empty()) {
      h["optimizer"] = nullptr;
    } else {
      h["optimizer"] = {{"name", d.optimizer.name},
                        {"hyperparameters", d.optimizer.hyperparameters},
                        {"step", d.optimizer.step},
                        {"state", with_state}};
    }
    h["epoch"] = d.epoch;
    h["global_step"] = d.global_step;
    json rng = json::array();
    for (std::uint64_t w : d.rng) rng.push_back(hex64(w));  // hex: exact in every JSON reader
    h["rng"] = rng;
    h["metrics"] = d.metrics;
    json bl = json::array();
    for (const BlockOut& b : blocks)
      bl.push_back({{"name", b.name},
                    {"dtype", dtype_name(b.dtype)},
                    {"count", b.count},
                    {"bytes", b.bytes()},
                    {"crc32", crc32_of(b.data, b.bytes())}});
    h["blocks"] = bl;
    header = h.dump();  // strict UTF-8: throws on invalid strings
  } catch (const json::exception& e) {
    return absl::InvalidArgumentError(absl::StrCat("checkpoint: cannot encode header: ", e.what()));
  }

  unsigned char pre[kPreambleSize];
  std::memcpy(pre, kCheckpointMagic, 8);
  put_u32(pre + 8, kCheckpointVersion);
  put_u64(pre + 12, header.size());
  // The header CRC also covers version and length, so a corrupted length is caught.
  put_u32(pre + 20, crc32_of(header.data(), header.size(), crc32_of(pre + 8, 12)));

  // Temporary name unique within the process (counter) and across processes (pid).
  static std::atomic<unsigned> counter{0};
  const std::string tmp = absl::StrCat(path, ".tmp.", ::getpid(), ".", counter.fetch_add(1));
  Fd fd(::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644));
  if (fd.get() < 0) return errno_status(errno, "create", tmp);

  absl::Status st = write_all(fd.get(), pre, sizeof pre, tmp);
  if (st.ok()) st = write_all(fd.get(), header.data(), header.size(), tmp);
  for (const BlockOut& b : blocks)
    if (st.ok()) st = write_all(fd.get(), b.data, b.bytes(), tmp);
  if (st.ok() && ::fsync(fd.get()) != 0) st = errno_status(errno, "fsync", tmp);
  if (fd.close() != 0 && st.ok()) st = errno_status(errno, "close", tmp);
  if (st.ok() && ::rename(tmp.c_str(), path.c_str()) != 0) st = errno_status(errno, "rename to", path);
  if (!st.ok()) {
    ::unlink(tmp.c_str());
    return st;
  }
  // Make the rename itself durable.  Failure here leaves a complete file: not an error.
  const std::size_t slash = path.rfind('/');
  const std::string dir = slash == std::string::npos ? "." : (slash == 0 ? "/" : path.substr(0, slash));
  Fd dfd(::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC));
  if (dfd.get() >= 0) ::fsync(dfd.get());
  return absl::OkStatus();
}

// ------------------------------------------------------------------------------------- load

namespace {

// Header field readers: every failure is DataLoss with the field named.
class HeaderReader {
 public:
  explicit HeaderReader(const std::string& path) : path_(path) {}

  absl::Status fail(absl::string_view what) const { return data_loss(path_, absl::StrCat("header: ", what)); }

  absl::StatusOr<const json*> field(const json& obj, const char* key, absl::string_view ctx) const {
    if (!obj.is_object()) return fail(absl::StrCat(ctx, " is not an object"));
    auto it = obj.find(key);
    if (it == obj.end()) return fail(absl::StrCat(ctx, " lacks \"", key, "\""));
    return &*it;
  }

  absl::StatusOr<std::uint64_t> u64(const json& obj, const char* key, absl::string_view ctx,
                                    std::uint64_t max = std::numeric_limits<std::uint64_t>::max()) const {
    auto f = field(obj, key, ctx);
    if (!f.ok()) return f.status();
    if (!(*f)->is_number_unsigned())
      return fail(absl::StrCat(ctx, ".", key, " is not a non-negative integer"));
    const std::uint64_t v = (*f)->get<std::uint64_t>();
    if (v > max) return fail(absl::StrCat(ctx, ".", key, " = ", v, " is out of range (max ", max, ")"));
    return v;
  }

  absl::StatusOr<std::string> str(const json& obj, const char* key, absl::string_view ctx) const {
    auto f = field(obj, key, ctx);
    if (!f.ok()) return f.status();
    if (!(*f)->is_string()) return fail(absl::StrCat(ctx, ".", key, " is not a string"));
    return (*f)->get<std::string>();
  }

 private:
  const std::string& path_;
};

struct BlockIn {
  std::string name;
  StorageDtype dtype = StorageDtype::kFloat32;
  std::uint64_t count = 0;
  std::uint64_t bytes = 0;
  std::uint32_t crc = 0;
};

// lhs = value of a StatusOr expression, or return its status.
#define AUTORIG_ASSIGN(lhs, expr)                      \
  do {                                                 \
    auto autorig_r_ = (expr);                          \
    if (!autorig_r_.ok()) return autorig_r_.status();  \
    lhs = *std::move(autorig_r_);                      \
  } while (0)

absl::Status parse_tensors(const HeaderReader& hr, const json& h, const char* key, std::uint64_t cap,
                           std::vector<CheckpointTensor>& out, std::uint64_t& total,
                           StorageDtype block_dtype) {
  const json* list = nullptr;
  AUTORIG_ASSIGN(list, hr.field(h, key, "header"));
  if (!list->is_array()) return hr.fail(absl::StrCat(key, " is not an array"));
  total = 0;
  for (std::size_t i = 0; i < list->size(); ++i) {
    const json& t = (*list)[i];
    const std::string ctx = absl::StrCat(key, "[", i, "]");
    CheckpointTensor ct;
    std::uint64_t rows = 0, cols = 0;
    AUTORIG_ASSIGN(ct.name, hr.str(t, "name", ctx));
    // Bounded by the block's element count (itself bounded by the file size): no overflow.
    AUTORIG_ASSIGN(rows, hr.u64(t, "rows", ctx, cap));
    AUTORIG_ASSIGN(cols, hr.u64(t, "cols", ctx, cap));
    std::string dtype;
    AUTORIG_ASSIGN(dtype, hr.str(t, "dtype", ctx));
    if (ct.name.empty()) return hr.fail(absl::StrCat(ctx, " has an empty name"));
    if (rows == 0 || cols == 0) return hr.fail(absl::StrCat(ctx, " \"", ct.name, "\" is empty"));
    if (dtype != dtype_name(block_dtype))
      return hr.fail(absl::StrCat(ctx, " dtype ", dtype, " differs from its block's ", dtype_name(block_dtype)));
    if (rows > cap / cols || total + rows * cols > cap)
      return hr.fail(absl::StrCat(key, " hold more elements than their block (", cap, ")"));
    total += rows * cols;
    ct.rows = static_cast<Index>(rows);
    ct.cols = static_cast<Index>(cols);
    out.push_back(std::move(ct));
  }
  return absl::OkStatus();
}

template <class V>
absl::Status read_block(int fd, const BlockIn& b, std::uint64_t offset, V& out, const std::string& path) {
  out.resize(static_cast<std::size_t>(b.count));
  if (absl::Status s = read_at(fd, out.data(), static_cast<std::size_t>(b.bytes), offset, path); !s.ok())
    return s;
  const std::uint32_t crc = crc32_of(out.data(), static_cast<std::size_t>(b.bytes));
  if (crc != b.crc)
    return data_loss(path, absl::StrCat("CRC mismatch in block \"", b.name, "\" (stored ", b.crc,
                                        ", computed ", crc, ")"));
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<CheckpointData> load_checkpoint(const std::string& path) {
  Fd fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC));
  if (fd.get() < 0) return errno_status(errno, "open", path);
  struct stat stt {};
  if (::fstat(fd.get(), &stt) != 0) return errno_status(errno, "stat", path);
  if (!S_ISREG(stt.st_mode))
    return absl::InvalidArgumentError(absl::StrCat("checkpoint ", path, ": not a regular file"));
  const auto file_size = static_cast<std::uint64_t>(stt.st_size);

  // Preamble.  A short file whose bytes are a prefix of the magic is a truncated
  // checkpoint; anything else is not a checkpoint at all.
  unsigned char pre[kPreambleSize] = {};
  const std::size_t have = static_cast<std::size_t>(std::min<std::uint64_t>(file_size, kPreambleSize));
  if (absl::Status s = read_at(fd.get(), pre, have, 0, path); !s.ok()) return s;
  if (std::memcmp(pre, kCheckpointMagic, std::min<std::size_t>(have, 8)) != 0)
    return absl::InvalidArgumentError(absl::StrCat("checkpoint ", path, ": not an autorig checkpoint (bad magic)"));
  if (have < 12)
    return data_loss(path, absl::StrCat("truncated: ", file_size, " bytes, smaller than the ",
                                        kPreambleSize, "-byte preamble"));
  const std::uint32_t version = get_u32(pre + 8);
  if (version != kCheckpointVersion)
    return absl::UnimplementedError(absl::StrCat("checkpoint ", path, ": format version ", version,
                                                 " is not supported (this build reads version ",
                                                 kCheckpointVersion, ")"));
  if (have < kPreambleSize)
    return data_loss(path, absl::StrCat("truncated: ", file_size, " bytes, smaller than the ",
                                        kPreambleSize, "-byte preamble"));
  const std::uint64_t header_len = get_u64(pre + 12);
  if (header_len > file_size - kPreambleSize)
    return data_loss(path, absl::StrCat("truncated or corrupt: header of ", header_len, " bytes but only ",
                                        file_size - kPreambleSize, " bytes follow the preamble"));
  std::string header(static_cast<std::size_t>(header_len), '\0');
  if (absl::Status s = read_at(fd.get(), header.data(), header.size(), kPreambleSize, path); !s.ok())
    return s;
  const std::uint32_t header_crc = crc32_of(header.data(), header.size(), crc32_of(pre + 8, 12));
  if (header_crc != get_u32(pre + 20)) return data_loss(path, "header CRC mismatch");

  HeaderReader hr(path);
  CheckpointData d;
  try {
    if (absl::Status st = io::check_json_depth(header, io::JsonLimits{}.max_depth, "header"); !st.ok())
      return data_loss(path, std::string(st.message()));
    const json h = json::parse(header, nullptr, /*allow_exceptions=*/false);
    if (h.is_discarded() || !h.is_object()) return data_loss(path, "header is not a JSON object");

    // Blocks first: their sizes, capped by the file size, bound everything else.
    const json* blocks_json = nullptr;
    AUTORIG_ASSIGN(blocks_json, hr.field(h, "blocks", "header"));
    if (!blocks_json->is_array()) return hr.fail("blocks is not an array");
    std::vector<BlockIn> blocks;
    const std::uint64_t data_size = file_size - kPreambleSize - header_len;
    std::uint64_t sum = 0;
    for (std::size_t i = 0; i < blocks_json->size(); ++i) {
      const json& bj = (*blocks_json)[i];
      const std::string ctx = absl::StrCat("blocks[", i, "]");
      BlockIn b;
      std::string dtype;
      AUTORIG_ASSIGN(b.name, hr.str(bj, "name", ctx));
      AUTORIG_ASSIGN(dtype, hr.str(bj, "dtype", ctx));
      AUTORIG_ASSIGN(b.count, hr.u64(bj, "count", ctx));
      AUTORIG_ASSIGN(b.bytes, hr.u64(bj, "bytes", ctx));
      std::uint64_t crc = 0;
      AUTORIG_ASSIGN(crc, hr.u64(bj, "crc32", ctx, 0xffffffffu));
      b.crc = static_cast<std::uint32_t>(crc);
      if (dtype == "float32")
        b.dtype = StorageDtype::kFloat32;
      else if (dtype == "float16")
        b.dtype = StorageDtype::kFloat16;
      else
        return hr.fail(absl::StrCat(ctx, " has unknown dtype \"", dtype, "\""));
      const std::uint64_t k = dtype_bytes(b.dtype);
      if (b.bytes % k != 0 || b.bytes / k != b.count)
        return hr.fail(absl::StrCat(ctx, " \"", b.name, "\": ", b.bytes, " bytes for ", b.count, " ", dtype));
      const char* const expected[] = {kBlockParams, kBlockBuffers, kBlockM, kBlockV};
      if (i >= 4 || b.name != expected[i])
        return hr.fail(absl::StrCat(ctx, " is \"", b.name, "\", expected \"",
                                    i < 4 ? expected[i] : "(none)", "\""));
      if (i > 0 && b.dtype != StorageDtype::kFloat32)
        return hr.fail(absl::StrCat(ctx, " \"", b.name, "\" must be float32"));
      // Saturate just past the file size: a lying block size can neither overflow the
      // sum nor make a later one look small.
      sum = std::min(sum + std::min(b.bytes, file_size + 1), file_size + 1);
      blocks.push_back(std::move(b));
    }
    if (blocks.size() != 2 && blocks.size() != 4)
      return hr.fail(absl::StrCat(blocks.size(), " blocks, expected 2 (params, buffers) or 4 (+ optimizer)"));
    if (sum > data_size)
      return data_loss(path, absl::StrCat("truncated: the header announces ",
                                          sum > file_size ? "more than the file's " : "", sum > file_size ? file_size : sum,
                                          " data bytes, the file holds ", data_size));
    if (sum < data_size)
      return data_loss(path, absl::StrCat(data_size - sum, " trailing bytes after the last block"));

    d.param_storage = blocks[0].dtype;
    std::uint64_t n_params = 0, n_buffers = 0;
    if (absl::Status s = parse_tensors(hr, h, "params", blocks[0].count, d.params, n_params, blocks[0].dtype);
        !s.ok())
      return s;
    if (absl::Status s = parse_tensors(hr, h, "buffers", blocks[1].count, d.buffers, n_buffers,
                                       StorageDtype::kFloat32);
        !s.ok())
      return s;
    if (n_params != blocks[0].count)
      return hr.fail(absl::StrCat("params hold ", n_params, " elements, their block ", blocks[0].count));
    if (n_buffers != blocks[1].count)
      return hr.fail(absl::StrCat("buffers hold ", n_buffers, " elements, their block ", blocks[1].count));
    std::unordered_map<std::string_view, int> seen;
    for (const auto* list : {&d.params, &d.buffers})
      for (const CheckpointTensor& t : *list)
        if (!seen.emplace(t.name, 0).second) return hr.fail(absl::StrCat("duplicate tensor \"", t.name, "\""));

    const json* mc = nullptr;
    AUTORIG_ASSIGN(mc, hr.field(h, "model_config", "header"));
    if (!mc->is_object()) return hr.fail("model_config is not an object");
    d.model_config = *mc;
    const json* metrics = nullptr;
    AUTORIG_ASSIGN(metrics, hr.field(h, "metrics", "header"));
    if (!metrics->is_object()) return hr.fail("metrics is not an object");
    d.metrics = *metrics;

    constexpr auto kMaxI64 = static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max());
    std::uint64_t u = 0;
    AUTORIG_ASSIGN(u, hr.u64(h, "epoch", "header", kMaxI64));
    d.epoch = static_cast<std::int64_t>(u);
    AUTORIG_ASSIGN(u, hr.u64(h, "global_step", "header", kMaxI64));
    d.global_step = static_cast<std::int64_t>(u);

    const json* rng = nullptr;
    AUTORIG_ASSIGN(rng, hr.field(h, "rng", "header"));
    if (!rng->is_array() || rng->size() != 4) return hr.fail("rng is not an array of 4 words");
    for (std::size_t i = 0; i < 4; ++i) {
      const json& w = (*rng)[i];
      const std::string s = w.is_string() ? w.get<std::string>() : std::string();
      if (s.size() != 16 || s.find_first_not_of("0123456789abcdef") != std::string::npos)
        return hr.fail(absl::StrCat("rng[", i, "] is not 16 lowercase hex digits"));
      d.rng[i] = std::stoull(s, nullptr, 16);
    }

    const json* opt = nullptr;
    AUTORIG_ASSIGN(opt, hr.field(h, "optimizer", "header"));
    bool with_state = false;
    if (!opt->is_null()) {
      AUTORIG_ASSIGN(d.optimizer.name, hr.str(*opt, "name", "optimizer"));
      if (d.optimizer.name.empty()) return hr.fail("optimizer.name is empty");
      const json* hp = nullptr;
      AUTORIG_ASSIGN(hp, hr.field(*opt, "hyperparameters", "optimizer"));
      if (!hp->is_object()) return hr.fail("optimizer.hyperparameters is not an object");
      d.optimizer.hyperparameters = *hp;
      AUTORIG_ASSIGN(u, hr.u64(*opt, "step", "optimizer", kMaxI64));
      d.optimizer.step = static_cast<std::int64_t>(u);
      const json* st = nullptr;
      AUTORIG_ASSIGN(st, hr.field(*opt, "state", "optimizer"));
      if (!st->is_boolean()) return hr.fail("optimizer.state is not a boolean");
      with_state = st->get<bool>();
    }
    if (with_state != (blocks.size() == 4))
      return hr.fail(with_state ? "optimizer.state is true but the moment blocks are missing"
                                : "moment blocks present without optimizer state");
    if (with_state && (blocks[2].count != n_params || blocks[3].count != n_params))
      return hr.fail(absl::StrCat("optimizer moments hold ", blocks[2].count, "/", blocks[3].count,
                                  " elements, parameters ", n_params));

    // Data.  Every size was checked against the file size above.
    std::uint64_t off = kPreambleSize + header_len;
    if (blocks[0].dtype == StorageDtype::kFloat16) {
      std::vector<std::uint16_t> half;
      if (absl::Status s = read_block(fd.get(), blocks[0], off, half, path); !s.ok()) return s;
      d.param_values.resize(half.size());
      for (std::size_t i = 0; i < half.size(); ++i) d.param_values[i] = half_to_float(half[i]);
    } else if (absl::Status s = read_block(fd.get(), blocks[0], off, d.param_values, path); !s.ok()) {
      return s;
    }
    off += blocks[0].bytes;
    if (absl::Status s = read_block(fd.get(), blocks[1], off, d.buffer_values, path); !s.ok()) return s;
    off += blocks[1].bytes;
    if (with_state) {
      if (absl::Status s = read_block(fd.get(), blocks[2], off, d.optimizer.m, path); !s.ok()) return s;
      off += blocks[2].bytes;
      if (absl::Status s = read_block(fd.get(), blocks[3], off, d.optimizer.v, path); !s.ok()) return s;
    }
  } catch (const std::exception& e) {  // json access and allocation: a safety net, not a path
    return data_loss(path, absl::StrCat("unreadable header: ", e.what()));
  }
  return d;
}

#undef AUTORIG_ASSIGN

// ---------------------------------------------------------------------- model and optimizer

void capture_model(const ParamStore<float>& store, CheckpointData& d) {
  d.params.clear();
  d.buffers.clear();
  for (const TensorSpec& s : store.param_specs()) d.params.push_back({s.name, s.rows, s.cols});
  for (const TensorSpec& s : store.buffer_specs()) d.buffers.push_back({s.name, s.rows, s.cols});
  d.param_values.assign(store.values(), store.values() + store.size());
  d.buffer_values.assign(store.buffers(), store.buffers() + store.buffer_size());
}

void capture_optimizer(const AdamOptimizer<float>& opt, CheckpointData& d) {
  d.optimizer.name = std::string(variant_name(opt.config().variant));
  d.optimizer.hyperparameters = hyperparameters_json(opt.config());
  d.optimizer.step = opt.step_count();
  d.optimizer.m = opt.m();
  d.optimizer.v = opt.v();
}

namespace {

struct Copy {
  Index src, dst, n;
};

// For every model tensor, where its values are in the checkpoint's concatenation.
absl::StatusOr<std::vector<Copy>> match(const std::vector<CheckpointTensor>& ckpt, std::size_t n_values,
                                        const std::vector<TensorSpec>& model, absl::string_view kind) {
  std::unordered_map<std::string_view, std::pair<const CheckpointTensor*, Index>> by_name;
  Index off = 0;
  for (const CheckpointTensor& t : ckpt) {
    if (!by_name.emplace(t.name, std::make_pair(&t, off)).second)
      return absl::FailedPreconditionError(absl::StrCat("checkpoint: duplicate ", kind, " \"", t.name, "\""));
    off += t.size();
  }
  if (static_cast<std::size_t>(off) != n_values)
    return absl::FailedPreconditionError(absl::StrCat("checkpoint: ", kind, " tensors hold ", off,
                                                      " elements but ", n_values, " values are present"));
  std::vector<Copy> copies;
  for (const TensorSpec& s : model) {
    auto it = by_name.find(s.name);
    if (it == by_name.end())
      return absl::FailedPreconditionError(absl::StrCat("architecture mismatch: model ", kind, " \"", s.name,
                                                        "\" (", shape_str(s.rows, s.cols),
                                                        ") is missing from the checkpoint"));
    const CheckpointTensor& t = *it->second.first;
    if (t.rows != s.rows || t.cols != s.cols)
      return absl::FailedPreconditionError(absl::StrCat("architecture mismatch: ", kind, " \"", s.name,
                                                        "\" is ", shape_str(s.rows, s.cols), " in the model but ",
                                                        shape_str(t.rows, t.cols), " in the checkpoint"));
    copies.push_back({it->second.second, s.offset, s.size()});
  }
  if (ckpt.size() != model.size()) {  // all model tensors found, so the checkpoint has extras
    std::unordered_map<std::string_view, int> in_model;
    for (const TensorSpec& s : model) in_model.emplace(s.name, 0);
    for (const CheckpointTensor& t : ckpt)
      if (!in_model.count(t.name))
        return absl::FailedPreconditionError(absl::StrCat("architecture mismatch: checkpoint ", kind, " \"",
                                                          t.name, "\" does not exist in the model"));
  }
  return copies;
}

void apply(const std::vector<Copy>& copies, const float* src, float* dst) {
  for (const Copy& c : copies) std::copy(src + c.src, src + c.src + c.n, dst + c.dst);
}

}  // namespace

absl::Status restore_into(const CheckpointData& d, ParamStore<float>& store) {
  if (store.size() > 0 && store.values() == nullptr)
    return absl::FailedPreconditionError("restore_into: the parameter store is not finalized");
  auto pc = match(d.params, d.param_values.size(), store.param_specs(), "parameter");
  if (!pc.ok()) return pc.status();
  auto bc = match(d.buffers, d.buffer_values.size(), store.buffer_specs(), "buffer");
  if (!bc.ok()) return bc.status();
  apply(*pc, d.param_values.data(), store.values());
  apply(*bc, d.buffer_values.data(), store.buffers());
  return absl::OkStatus();
}

absl::StatusOr<PartialRestore> restore_matching(const CheckpointData& d, ParamStore<float>& store) {
  if (store.size() > 0 && store.values() == nullptr)
    return absl::FailedPreconditionError("restore_matching: the parameter store is not finalized");
  // Both tensor lists are checked before anything is copied: on error the store is unchanged.
  for (const auto& [ckpt, n_values, kind] : {std::tuple{&d.params, d.param_values.size(), "parameter"},
                                             std::tuple{&d.buffers, d.buffer_values.size(), "buffer"}}) {
    Index total = 0;
    for (const CheckpointTensor& t : *ckpt) total += t.size();
    if (static_cast<std::size_t>(total) != n_values)
      return absl::FailedPreconditionError(absl::StrCat("checkpoint: ", kind, " tensors hold ", total,
                                                        " elements but ", n_values, " values are present"));
  }
  PartialRestore report;
  auto copy_kind = [&](const std::vector<CheckpointTensor>& ckpt, const std::vector<float>& values,
                       const std::vector<TensorSpec>& model, float* dst) {
    std::unordered_map<std::string_view, std::pair<const CheckpointTensor*, Index>> by_name;
    Index off = 0;
    for (const CheckpointTensor& t : ckpt) {
      by_name.emplace(t.name, std::make_pair(&t, off));
      off += t.size();
    }
    for (const TensorSpec& s : model) {
      const auto it = by_name.find(s.name);
      const bool fits = it != by_name.end() && it->second.first->rows == s.rows && it->second.first->cols == s.cols;
      if (fits) std::copy_n(values.data() + it->second.second, s.size(), dst + s.offset);
      (fits ? report.copied : report.kept).push_back(s.name);
    }
  };
  copy_kind(d.params, d.param_values, store.param_specs(), store.values());
  copy_kind(d.buffers, d.buffer_values, store.buffer_specs(), store.buffers());
  return report;
}

absl::Status restore_optimizer(const CheckpointData& d, const ParamStore<float>& store,
                               AdamOptimizer<float>& opt) {
  const std::string want(variant_name(opt.config().variant));
  if (d.optimizer.name != want)
    return absl::FailedPreconditionError(absl::StrCat("checkpoint optimizer is \"", d.optimizer.name,
                                                      "\", the optimizer to restore is \"", want, "\""));
  if (d.optimizer.m.empty() && !d.param_values.empty())
    return absl::FailedPreconditionError(absl::StrCat(
        "checkpoint has no optimizer state",
        d.param_storage == StorageDtype::kFloat16 ? " (float16 checkpoints omit it)" : ""));
  if (opt.size() != store.size())
    return absl::FailedPreconditionError(
        absl::StrCat("restore_optimizer: optimizer holds ", opt.size(), " elements, model ", store.size()));
  auto pc = match(d.params, d.param_values.size(), store.param_specs(), "parameter");
  if (!pc.ok()) return pc.status();
  if (d.optimizer.m.size() != d.param_values.size() || d.optimizer.v.size() != d.param_values.size())
    return absl::FailedPreconditionError("checkpoint optimizer state differs in size from its parameters");
  std::vector<float> m(static_cast<std::size_t>(store.size())), v(m.size());
  apply(*pc, d.optimizer.m.data(), m.data());
  apply(*pc, d.optimizer.v.data(), v.data());
  return opt.set_state(std::move(m), std::move(v), d.optimizer.step);
}

}  // namespace autorig::nn
