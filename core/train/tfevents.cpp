#include "core/train/tfevents.h"

#include <absl/status/status.h>

#include <array>
#include <bit>
#include <cstring>

namespace autorig::train {
namespace {

constexpr std::array<std::uint32_t, 256> make_crc32c_table() {
  std::array<std::uint32_t, 256> t{};
  for (std::uint32_t i = 0; i < 256; ++i) {
    std::uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1) ? (c >> 1) ^ 0x82F63B78u : c >> 1;  // reflected Castagnoli
    t[i] = c;
  }
  return t;
}
constexpr auto kCrc32cTable = make_crc32c_table();

void put_le(std::string& out, std::uint64_t v, int bytes) {
  for (int i = 0; i < bytes; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xFF));
}
std::uint64_t get_le(std::string_view in, std::size_t at, int bytes) {
  std::uint64_t v = 0;
  for (int i = 0; i < bytes; ++i) v |= static_cast<std::uint64_t>(static_cast<unsigned char>(in[at + i])) << (8 * i);
  return v;
}
void put_varint(std::string& out, std::uint64_t v) {
  while (v >= 0x80) {
    out.push_back(static_cast<char>((v & 0x7F) | 0x80));
    v >>= 7;
  }
  out.push_back(static_cast<char>(v));
}
void put_tag(std::string& out, int field, int wire) { put_varint(out, static_cast<std::uint64_t>(field << 3 | wire)); }
void put_bytes(std::string& out, int field, std::string_view bytes) {
  put_tag(out, field, 2);
  put_varint(out, bytes.size());
  out.append(bytes);
}

std::string event_header(double wall_time, std::int64_t step) {
  std::string e;
  put_tag(e, 1, 1);
  put_le(e, std::bit_cast<std::uint64_t>(wall_time), 8);
  if (step != 0) {
    put_tag(e, 2, 0);
    put_varint(e, static_cast<std::uint64_t>(step));
  }
  return e;
}

// Protobuf reader over one message: field by field.
struct ProtoReader {
  std::string_view in;
  std::size_t at = 0;
  bool ok = true;
  bool done() const { return at >= in.size() || !ok; }
  std::uint64_t varint() {
    std::uint64_t v = 0;
    for (int shift = 0; shift < 64; shift += 7) {
      if (at >= in.size()) return ok = false, 0;
      const auto b = static_cast<unsigned char>(in[at++]);
      v |= static_cast<std::uint64_t>(b & 0x7F) << shift;
      if (!(b & 0x80)) return v;
    }
    return ok = false, 0;
  }
  std::uint64_t fixed(int bytes) {
    if (at + static_cast<std::size_t>(bytes) > in.size()) return ok = false, 0;
    const auto v = get_le(in, at, bytes);
    at += static_cast<std::size_t>(bytes);
    return v;
  }
  std::string_view bytes() {
    const auto n = varint();
    if (!ok || n > in.size() - at) return ok = false, std::string_view{};
    const auto s = in.substr(at, n);
    at += n;
    return s;
  }
  void skip(int wire) {
    switch (wire) {
      case 0: varint(); break;
      case 1: fixed(8); break;
      case 2: bytes(); break;
      case 5: fixed(4); break;
      default: ok = false;
    }
  }
};

}  // namespace

std::uint32_t crc32c(std::string_view bytes) {
  std::uint32_t c = 0xFFFFFFFFu;
  for (unsigned char b : bytes) c = kCrc32cTable[(c ^ b) & 0xFF] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

std::uint32_t masked_crc32c(std::string_view bytes) {
  const std::uint32_t c = crc32c(bytes);
  return ((c >> 15) | (c << 17)) + 0xa282ead8u;
}

std::string tfrecord(std::string_view data) {
  std::string out, len;
  put_le(len, data.size(), 8);
  out += len;
  put_le(out, masked_crc32c(len), 4);
  out.append(data);
  put_le(out, masked_crc32c(data), 4);
  return out;
}

std::string encode_version_event(double wall_time) {
  std::string e = event_header(wall_time, 0);
  put_bytes(e, 3, "brain.Event:2");
  return e;
}

std::string encode_scalar_event(double wall_time, std::int64_t step,
                                const std::map<std::string, double>& scalars) {
  std::string summary;
  for (const auto& [tag, value] : scalars) {
    std::string v;
    put_bytes(v, 1, tag);
    put_tag(v, 2, 5);
    put_le(v, std::bit_cast<std::uint32_t>(static_cast<float>(value)), 4);
    put_bytes(summary, 1, v);
  }
  std::string e = event_header(wall_time, step);
  put_bytes(e, 5, summary);
  return e;
}

absl::StatusOr<std::vector<std::string>> read_tfrecords(std::string_view bytes) {
  std::vector<std::string> records;
  std::size_t at = 0;
  while (at < bytes.size()) {
    if (bytes.size() - at < 12) return absl::DataLossError("tfrecord: truncated length");
    const std::string_view len = bytes.substr(at, 8);
    if (get_le(bytes, at + 8, 4) != masked_crc32c(len)) return absl::DataLossError("tfrecord: length CRC mismatch");
    const std::uint64_t n = get_le(bytes, at, 8);
    at += 12;
    if (n > bytes.size() - at || bytes.size() - at - n < 4) return absl::DataLossError("tfrecord: truncated data");
    const std::string_view data = bytes.substr(at, n);
    if (get_le(bytes, at + n, 4) != masked_crc32c(data)) return absl::DataLossError("tfrecord: data CRC mismatch");
    records.emplace_back(data);
    at += n + 4;
  }
  return records;
}

absl::StatusOr<DecodedEvent> decode_event(std::string_view proto) {
  DecodedEvent e;
  ProtoReader r{proto};
  while (!r.done()) {
    const auto key = r.varint();
    const int field = static_cast<int>(key >> 3), wire = static_cast<int>(key & 7);
    if (field == 1 && wire == 1) e.wall_time = std::bit_cast<double>(r.fixed(8));
    else if (field == 2 && wire == 0) e.step = static_cast<std::int64_t>(r.varint());
    else if (field == 3 && wire == 2) e.file_version = std::string(r.bytes());
    else if (field == 5 && wire == 2) {
      ProtoReader s{r.bytes()};
      while (!s.done()) {
        const auto sk = s.varint();
        if ((sk >> 3) != 1 || (sk & 7) != 2) { s.skip(static_cast<int>(sk & 7)); continue; }
        ProtoReader v{s.bytes()};
        std::string tag;
        float value = 0;
        while (!v.done()) {
          const auto vk = v.varint();
          if (vk == (1 << 3 | 2)) tag = std::string(v.bytes());
          else if (vk == (2 << 3 | 5)) value = std::bit_cast<float>(static_cast<std::uint32_t>(v.fixed(4)));
          else v.skip(static_cast<int>(vk & 7));
        }
        if (!v.ok) return absl::DataLossError("event: bad summary value");
        e.scalars[tag] = value;
      }
      if (!s.ok) return absl::DataLossError("event: bad summary");
    } else {
      r.skip(wire);
    }
  }
  if (!r.ok) return absl::DataLossError("event: malformed protobuf");
  return e;
}

absl::StatusOr<TfEventWriter> TfEventWriter::open(const std::string& dir, double wall_time, const std::string& host) {
  TfEventWriter w;
  w.path_ = dir + "/events.out.tfevents." + std::to_string(static_cast<std::int64_t>(wall_time)) + "." + host;
  w.out_.open(w.path_, std::ios::binary | std::ios::app);
  if (!w.out_) return absl::PermissionDeniedError("tfevents: cannot open " + w.path_);
  const std::string rec = tfrecord(encode_version_event(wall_time));
  w.out_.write(rec.data(), static_cast<std::streamsize>(rec.size()));
  w.out_.flush();
  return w;
}

void TfEventWriter::write_scalars(double wall_time, std::int64_t step, const std::map<std::string, double>& scalars) {
  const std::string rec = tfrecord(encode_scalar_event(wall_time, step, scalars));
  out_.write(rec.data(), static_cast<std::streamsize>(rec.size()));
  out_.flush();
}

}  // namespace autorig::train
