#include "core/io/zip_writer.h"

#include "core/io/little_endian.h"

#include "absl/strings/str_cat.h"

#include <zlib.h>

#include <cstdint>
#include <fstream>
#include <limits>

namespace autorig::io {
namespace {

using absl::StrCat;

// Raw deflate (no zlib header), as zip method 8 wants; empty on failure.
std::string deflate_raw(const std::string& in) {
  z_stream z{};
  if (deflateInit2(&z, 6, Z_DEFLATED, -15, 8, Z_DEFAULT_STRATEGY) != Z_OK) return {};
  std::string out(deflateBound(&z, static_cast<uLong>(in.size())), '\0');
  z.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(in.data()));
  z.avail_in = static_cast<uInt>(in.size());
  z.next_out = reinterpret_cast<Bytef*>(out.data());
  z.avail_out = static_cast<uInt>(out.size());
  const int rc = deflate(&z, Z_FINISH);
  out.resize(z.total_out);
  deflateEnd(&z);
  return rc == Z_STREAM_END ? out : std::string();
}

}  // namespace

absl::Status check_zip_member_name(std::string_view name) {
  const auto bad = [&](std::string_view why) {
    return absl::InvalidArgumentError(StrCat("zip: member name '", std::string(name), "' ", std::string(why)));
  };
  if (name.empty()) return absl::InvalidArgumentError("zip: empty member name");
  if (name.size() > 0xFFFF) return bad("is longer than 65535 bytes");
  if (name.front() == '/') return bad("is absolute");
  if (name.back() == '/') return bad("names a directory");
  for (const char c : name) {
    if (c == '\\') return bad("contains a backslash");
    if (c == '\0') return bad("contains a NUL byte");
  }
  for (std::size_t begin = 0; begin <= name.size();) {
    std::size_t end = name.find('/', begin);
    if (end == std::string_view::npos) end = name.size();
    const std::string_view part = name.substr(begin, end - begin);
    if (part.empty()) return bad("has an empty path component");
    if (part == "." || part == "..") return bad("has a '.' or '..' component");
    begin = end + 1;
  }
  return absl::OkStatus();
}

absl::Status ZipWriter::add(std::string_view name, std::string bytes) {
  if (absl::Status s = check_zip_member_name(name); !s.ok()) return s;
  if (contains(name)) return absl::InvalidArgumentError(StrCat("zip: duplicate member '", std::string(name), "'"));
  members_.emplace_back(std::string(name), std::move(bytes));
  return absl::OkStatus();
}

bool ZipWriter::contains(std::string_view name) const {
  for (const auto& m : members_)
    if (m.first == name) return true;
  return false;
}

absl::Status ZipWriter::write_to(const std::function<void(std::string_view)>& sink) const {
  constexpr std::uint32_t kDosDate = (0u << 9) | (1u << 5) | 1u;  // 1980-01-01
  constexpr std::uint64_t kLimit = std::numeric_limits<std::uint32_t>::max();
  if (members_.size() >= 0xFFFF) return absl::InvalidArgumentError("zip: 65535 members or more need zip64");
  std::string central;
  std::uint64_t offset = 0;
  for (const auto& member : members_) {
    // Named references, not a structured binding: clang 14 cannot capture bindings in the
    // lambda below (C++20 allows it; the fuzz build's clang does not).
    const std::string& name = member.first;
    const std::string& data = member.second;
    if (data.size() >= kLimit) return absl::InvalidArgumentError(StrCat("zip: member ", name, " needs zip64"));
    if (offset >= kLimit) return absl::InvalidArgumentError("zip: archive needs zip64");
    const auto crc = static_cast<std::uint32_t>(
        crc32(crc32(0L, Z_NULL, 0), reinterpret_cast<const Bytef*>(data.data()), static_cast<uInt>(data.size())));
    std::string packed;
    std::uint32_t method = 0;
    if (compression_ == ZipCompression::kDeflated) {
      packed = deflate_raw(data);
      if (!packed.empty() && packed.size() < data.size()) method = 8;
    }
    const std::string_view body = method == 8 ? std::string_view(packed) : std::string_view(data);
    auto header = [&](std::string& s, bool is_central) {
      put32(s, is_central ? 0x02014b50 : 0x04034b50);
      if (is_central) put16(s, 0x0314);  // made by: unix, zip 2.0
      put16(s, 20);                      // version needed: 2.0
      put16(s, 0);                       // flags
      put16(s, method);
      put16(s, 0);                       // time 00:00
      put16(s, kDosDate);
      put32(s, crc);
      put32(s, static_cast<std::uint32_t>(body.size()));
      put32(s, static_cast<std::uint32_t>(data.size()));
      put16(s, static_cast<std::uint32_t>(name.size()));
      put16(s, 0);  // extra
      if (is_central) {
        put16(s, 0);                     // comment
        put16(s, 0);                     // disk
        put16(s, 0);                     // internal attributes
        put32(s, 0100644u << 16);        // external: a regular file, rw-r--r--
        put32(s, static_cast<std::uint32_t>(offset));
      }
      s += name;
    };
    std::string local;
    header(local, false);
    sink(local);
    sink(body);
    header(central, true);
    offset += local.size() + body.size();
  }
  if (offset + central.size() >= kLimit) return absl::InvalidArgumentError("zip: archive needs zip64");
  std::string end;
  put32(end, 0x06054b50);
  put16(end, 0);
  put16(end, 0);
  put16(end, static_cast<std::uint32_t>(members_.size()));
  put16(end, static_cast<std::uint32_t>(members_.size()));
  put32(end, static_cast<std::uint32_t>(central.size()));
  put32(end, static_cast<std::uint32_t>(offset));
  put16(end, 0);
  sink(central);
  sink(end);
  return absl::OkStatus();
}

absl::StatusOr<std::string> ZipWriter::finish() const {
  std::string zip;
  const auto st = write_to([&](std::string_view piece) { zip.append(piece); });
  if (!st.ok()) return st;
  return zip;
}

absl::Status ZipWriter::save(const std::string& path) const {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) return absl::NotFoundError(StrCat("zip: cannot open ", path, " for writing"));
  const auto st =
      write_to([&](std::string_view piece) { f.write(piece.data(), static_cast<std::streamsize>(piece.size())); });
  if (!st.ok()) return st;
  f.close();
  if (!f) return absl::InternalError(StrCat("zip: write to ", path, " failed"));
  return absl::OkStatus();
}

}  // namespace autorig::io
