#include "core/io/npy.h"

#include <bit>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <optional>
#include <sstream>

namespace autorig::io {
namespace {

static_assert(std::endian::native == std::endian::little,
              "npy.cpp reads and writes little-endian data in place");

// absl::StrCat would do, but Debian's absl::string_view is not std::string_view.
template <class... A>
std::string StrCat(const A&... a) {
  std::ostringstream os;
  os.precision(17);
  (os << ... << a);
  return os.str();
}
template <class... A>
void StrAppend(std::string* s, const A&... a) {
  *s += StrCat(a...);
}

constexpr std::string_view kMagic = "\x93NUMPY";
// No legitimate array has more elements than this; keeps size arithmetic overflow-free.
constexpr std::int64_t kMaxElements = std::int64_t{1} << 56;

absl::Status bad(std::string_view what, std::string_view msg) {
  return absl::InvalidArgumentError(StrCat(what, ": ", msg));
}

std::optional<NpyDtype> dtype_from_descr(std::string_view d) {
  // '=' is native order, which is little-endian here; 1-byte types use '|' (any order).
  if (d.size() != 3) return std::nullopt;
  const char order = d[0];
  const std::string_view code = d.substr(1);
  const bool little = order == '<' || order == '=' || order == '|';
  if (!little) return std::nullopt;
  if (code == "u1") return NpyDtype::kUInt8;
  if (code == "b1") return NpyDtype::kBool;
  if (order == '|') return std::nullopt;  // multi-byte types need an explicit order
  if (code == "f4") return NpyDtype::kFloat32;
  if (code == "f8") return NpyDtype::kFloat64;
  if (code == "i4") return NpyDtype::kInt32;
  if (code == "i8") return NpyDtype::kInt64;
  return std::nullopt;
}

// Parser for the header: a Python dict literal such as
//   {'descr': '<f8', 'fortran_order': False, 'shape': (2, 3), }
class HeaderParser {
 public:
  HeaderParser(std::string_view text, std::string_view what) : s_(text), what_(what) {}

  absl::Status parse(NpyArray& out) {
    bool have_descr = false, have_order = false, have_shape = false;
    skip_ws();
    if (!eat('{')) return error("header is not a dict (expected '{')");
    while (true) {
      skip_ws();
      if (eat('}')) break;
      std::string key;
      if (auto st = parse_string(key); !st.ok()) return st;
      skip_ws();
      if (!eat(':')) return error(StrCat("expected ':' after key '", key, "'"));
      skip_ws();
      if (key == "descr") {
        if (have_descr) return error("duplicate key 'descr'");
        have_descr = true;
        if (peek() == '[') return error("structured dtypes are not supported");
        std::string descr;
        if (auto st = parse_string(descr); !st.ok()) return st;
        const auto dt = dtype_from_descr(descr);
        if (!dt)
          return error(StrCat("unsupported dtype '", descr,
                                    "' (supported: <f4 <f8 <i4 <i8 |u1 |b1)"));
        out.dtype = *dt;
      } else if (key == "fortran_order") {
        if (have_order) return error("duplicate key 'fortran_order'");
        have_order = true;
        if (consume("True")) {
          out.fortran_order = true;
        } else if (consume("False")) {
          out.fortran_order = false;
        } else {
          return error("'fortran_order' must be True or False");
        }
      } else if (key == "shape") {
        if (have_shape) return error("duplicate key 'shape'");
        have_shape = true;
        if (auto st = parse_shape(out.shape); !st.ok()) return st;
      } else {
        return error(StrCat("unexpected key '", key, "'"));
      }
      skip_ws();
      if (eat(',')) continue;
      if (eat('}')) break;
      return error("expected ',' or '}' in the header dict");
    }
    skip_ws();
    if (pos_ != s_.size()) return error("trailing characters after the header dict");
    if (!have_descr || !have_order || !have_shape)
      return error("header lacks one of 'descr', 'fortran_order', 'shape'");
    return absl::OkStatus();
  }

 private:
  absl::Status error(std::string_view msg) const {
    return bad(what_, StrCat("malformed npy header at offset ", pos_, ": ", msg));
  }
  char peek() const { return pos_ < s_.size() ? s_[pos_] : '\0'; }
  bool eat(char c) {
    if (peek() != c) return false;
    ++pos_;
    return true;
  }
  bool consume(std::string_view word) {
    if (s_.substr(pos_, word.size()) != word) return false;
    pos_ += word.size();
    return true;
  }
  void skip_ws() {
    while (pos_ < s_.size() &&
           (s_[pos_] == ' ' || s_[pos_] == '\t' || s_[pos_] == '\n' || s_[pos_] == '\r'))
      ++pos_;
  }

  absl::Status parse_string(std::string& out) {
    const char quote = peek();
    if (quote != '\'' && quote != '"') return error("expected a quoted string");
    ++pos_;
    const std::size_t end = s_.find(quote, pos_);
    if (end == std::string_view::npos) return error("unterminated string");
    out.assign(s_.substr(pos_, end - pos_));
    pos_ = end + 1;
    return absl::OkStatus();
  }

  absl::Status parse_shape(std::vector<std::int64_t>& shape) {
    shape.clear();
    if (!eat('(')) return error("'shape' must be a tuple");
    bool trailing_comma = false;
    while (true) {
      skip_ws();
      if (eat(')')) break;
      if (peek() < '0' || peek() > '9') return error("shape entries must be non-negative integers");
      std::int64_t v = 0;
      while (peek() >= '0' && peek() <= '9') {
        v = v * 10 + (peek() - '0');
        if (v > kMaxElements) return error("shape entry too large");
        ++pos_;
      }
      shape.push_back(v);
      if (shape.size() > 64) return error("rank above 64");
      skip_ws();
      trailing_comma = eat(',');
      if (trailing_comma) continue;
      if (eat(')')) break;
      return error("expected ',' or ')' in 'shape'");
    }
    // Python needs "(n,)" for a 1-tuple; "(n)" is just an integer.
    if (shape.size() == 1 && !trailing_comma) return error("'shape' (n) is not a tuple; numpy writes (n,)");
    return absl::OkStatus();
  }

  std::string_view s_;
  std::string_view what_;
  std::size_t pos_ = 0;
};

std::uint32_t read_le(std::string_view bytes, std::size_t at, std::size_t n) {
  std::uint32_t v = 0;
  for (std::size_t i = 0; i < n; ++i)
    v |= static_cast<std::uint32_t>(static_cast<unsigned char>(bytes[at + i])) << (8 * i);
  return v;
}

// Element i of the storage, as double or as int64 (exact for the integer types).
template <class Out>
Out element(const NpyArray& a, std::size_t i) {
  const std::uint8_t* p = a.data.data() + i * a.itemsize();
  auto load = [p]<class T>(T) {
    T v;
    std::memcpy(&v, p, sizeof(T));
    return v;
  };
  switch (a.dtype) {
    case NpyDtype::kFloat32: return static_cast<Out>(load(float{}));
    case NpyDtype::kFloat64: return static_cast<Out>(load(double{}));
    case NpyDtype::kInt32: return static_cast<Out>(load(std::int32_t{}));
    case NpyDtype::kInt64: return static_cast<Out>(load(std::int64_t{}));
    case NpyDtype::kUInt8: return static_cast<Out>(*p);
    case NpyDtype::kBool: return static_cast<Out>(*p != 0 ? 1 : 0);
  }
  return Out{};
}

// Calls f(i, storage index of output element i) for every element in output `order`,
// stopping early when f returns false; no index table (8 bytes an element) is built.
template <class F>
void for_each_storage_index(const NpyArray& a, NpyOrder order, F&& f) {
  const std::size_t n = static_cast<std::size_t>(a.size());
  const bool same = (order == NpyOrder::kFortran) == a.fortran_order;
  if (same || a.shape.size() <= 1) {
    for (std::size_t i = 0; i < n; ++i)
      if (!f(i, i)) return;
    return;
  }
  const std::size_t r = a.shape.size();
  std::vector<std::size_t> stride(r);  // storage strides in elements
  std::size_t s = 1;
  for (std::size_t k = 0; k < r; ++k) {
    const std::size_t d = a.fortran_order ? k : r - 1 - k;
    stride[d] = s;
    s *= static_cast<std::size_t>(a.shape[d]);
  }
  // Walk the multi-index in output order: the last dim fastest for C, the first for F.
  std::vector<std::int64_t> mi(r, 0);
  std::size_t off = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (!f(i, off)) return;
    for (std::size_t k = 0; k < r; ++k) {
      const std::size_t d = order == NpyOrder::kC ? r - 1 - k : k;
      if (++mi[d] < a.shape[d]) {
        off += stride[d];
        break;
      }
      off -= stride[d] * static_cast<std::size_t>(a.shape[d] - 1);
      mi[d] = 0;
    }
  }
}

std::string shape_repr(const std::vector<std::int64_t>& shape) {
  std::string s = "(";
  for (std::size_t i = 0; i < shape.size(); ++i) {
    if (i > 0) s += ", ";
    StrAppend(&s, shape[i]);
  }
  if (shape.size() == 1) s += ",";
  return s + ")";
}

absl::StatusOr<std::int64_t> checked_size(const std::vector<std::int64_t>& shape,
                                          std::string_view what) {
  std::int64_t n = 1;
  for (const std::int64_t d : shape) {
    if (d < 0) return bad(what, "negative dimension in shape");
    if (d != 0 && n > kMaxElements / d) return bad(what, "shape has too many elements");
    n *= d;
  }
  return n;
}

template <class T>
absl::Status save_typed(const std::string& path, const T* data,
                        const std::vector<std::int64_t>& shape, NpyDtype dtype) {
  auto n = checked_size(shape, path);
  if (!n.ok()) return n.status();
  if (*n > 0 && data == nullptr) return bad(path, "null data for a non-empty array");
  NpyArray a;
  a.shape = shape;
  a.dtype = dtype;
  a.data.resize(static_cast<std::size_t>(*n) * sizeof(T));
  if (*n > 0) std::memcpy(a.data.data(), data, a.data.size());
  return save_npy(path, a);
}

}  // namespace

std::size_t npy_itemsize(NpyDtype dtype) {
  switch (dtype) {
    case NpyDtype::kFloat32: return 4;
    case NpyDtype::kFloat64: return 8;
    case NpyDtype::kInt32: return 4;
    case NpyDtype::kInt64: return 8;
    case NpyDtype::kUInt8: return 1;
    case NpyDtype::kBool: return 1;
  }
  return 0;
}

std::string_view npy_descr(NpyDtype dtype) {
  switch (dtype) {
    case NpyDtype::kFloat32: return "<f4";
    case NpyDtype::kFloat64: return "<f8";
    case NpyDtype::kInt32: return "<i4";
    case NpyDtype::kInt64: return "<i8";
    case NpyDtype::kUInt8: return "|u1";
    case NpyDtype::kBool: return "|b1";
  }
  return "";
}

std::int64_t NpyArray::size() const {
  std::int64_t n = 1;
  for (const std::int64_t d : shape) n *= d;
  return n;
}

std::vector<double> NpyArray::to_double(NpyOrder order) const {
  std::vector<double> out(static_cast<std::size_t>(size()));
  for_each_storage_index(*this, order, [&](std::size_t i, std::size_t at) {
    out[i] = element<double>(*this, at);
    return true;
  });
  return out;
}

std::vector<float> NpyArray::to_float(NpyOrder order) const {
  std::vector<float> out(static_cast<std::size_t>(size()));
  for_each_storage_index(*this, order, [&](std::size_t i, std::size_t at) {
    out[i] = dtype == NpyDtype::kFloat32 ? element<float>(*this, at) : static_cast<float>(element<double>(*this, at));
    return true;
  });
  return out;
}

absl::StatusOr<std::vector<std::int64_t>> NpyArray::to_int64(NpyOrder order) const {
  std::vector<std::int64_t> out(static_cast<std::size_t>(size()));
  const bool floating = dtype == NpyDtype::kFloat32 || dtype == NpyDtype::kFloat64;
  absl::Status status;
  for_each_storage_index(*this, order, [&](std::size_t i, std::size_t at) {
    if (!floating) {
      out[i] = element<std::int64_t>(*this, at);
      return true;
    }
    const double v = element<double>(*this, at);
    // 2^63 is exactly representable; anything at or beyond it does not fit.
    if (!(std::trunc(v) == v) || v >= 9223372036854775808.0 || v < -9223372036854775808.0) {
      status = absl::InvalidArgumentError(StrCat("npy to_int64: element ", i, " = ", v, " is not an int64 integer"));
      return false;
    }
    out[i] = static_cast<std::int64_t>(v);
    return true;
  });
  if (!status.ok()) return status;
  return out;
}

absl::StatusOr<NpyArray> parse_npy(std::string_view bytes, std::string_view what) {
  if (bytes.size() < kMagic.size() + 2 || bytes.substr(0, kMagic.size()) != kMagic)
    return bad(what, "not an npy file (bad magic)");
  const int major = static_cast<unsigned char>(bytes[6]);
  const int minor = static_cast<unsigned char>(bytes[7]);
  if ((major != 1 && major != 2) || minor != 0)
    return bad(what, StrCat("unsupported npy format version ", major, ".", minor,
                                  " (supported: 1.0, 2.0)"));
  const std::size_t len_bytes = major == 1 ? 2 : 4;
  const std::size_t preamble = 8 + len_bytes;
  if (bytes.size() < preamble) return bad(what, "truncated before the header length");
  const std::size_t header_len = read_le(bytes, 8, len_bytes);
  if (header_len > bytes.size() - preamble)
    return bad(what, StrCat("header length ", header_len, " exceeds the ",
                                  bytes.size() - preamble, " bytes after the preamble"));
  const std::string_view header = bytes.substr(preamble, header_len);
  if (header.find('\0') != std::string_view::npos) return bad(what, "NUL byte in the npy header");

  NpyArray a;
  HeaderParser parser(header, what);
  if (auto st = parser.parse(a); !st.ok()) return st;

  auto n = checked_size(a.shape, what);
  if (!n.ok()) return n.status();
  const std::size_t data_at = preamble + header_len;
  const std::size_t available = bytes.size() - data_at;
  // n ≤ 2^56 and itemsize ≤ 8: no overflow.
  const std::size_t needed = static_cast<std::size_t>(*n) * a.itemsize();
  if (needed != available)
    return bad(what, StrCat("shape ", shape_repr(a.shape), " of ", npy_descr(a.dtype),
                                  " needs ", needed, " data bytes, the file has ", available,
                                  needed > available ? " (truncated)" : " (trailing bytes)"));
  a.data.assign(bytes.begin() + static_cast<std::ptrdiff_t>(data_at), bytes.end());
  return a;
}

absl::StatusOr<NpyArray> load_npy(const std::string& path) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) return absl::NotFoundError(StrCat(path, ": cannot open"));
  const std::streamoff size = in.tellg();
  if (size < 0) return absl::InvalidArgumentError(StrCat(path, ": cannot determine size"));
  std::string bytes(static_cast<std::size_t>(size), '\0');
  in.seekg(0);
  if (!in.read(bytes.data(), size))
    return absl::InvalidArgumentError(StrCat(path, ": read failed"));
  return parse_npy(bytes, path);
}

absl::StatusOr<std::string> encode_npy(const NpyArray& a) {
  auto n = checked_size(a.shape, "encode_npy");
  if (!n.ok()) return n.status();
  if (a.data.size() != static_cast<std::size_t>(*n) * a.itemsize())
    return absl::InvalidArgumentError(
        StrCat("encode_npy: ", a.data.size(), " data bytes for shape ", shape_repr(a.shape),
                     " of ", npy_descr(a.dtype)));
  std::string header = StrCat("{'descr': '", npy_descr(a.dtype), "', 'fortran_order': ",
                                    a.fortran_order ? "True" : "False",
                                    ", 'shape': ", shape_repr(a.shape), ", }");
  // Pad with spaces and a final '\n' so that the data starts at a multiple of 64.
  std::size_t preamble = 10;
  std::size_t total = preamble + header.size() + 1;
  if ((total + 63) / 64 * 64 - preamble > 0xFFFF) {  // needs format 2.0
    preamble = 12;
    total = preamble + header.size() + 1;
  }
  const std::size_t padded = (total + 63) / 64 * 64;
  header.append(padded - total, ' ');
  header.push_back('\n');
  const std::size_t hlen = header.size();

  std::string out(kMagic);
  out.push_back(static_cast<char>(preamble == 10 ? 1 : 2));
  out.push_back(0);
  for (std::size_t i = 0; i < preamble - 8; ++i) out.push_back(static_cast<char>((hlen >> (8 * i)) & 0xFF));
  out += header;
  out.append(reinterpret_cast<const char*>(a.data.data()), a.data.size());
  return out;
}

absl::Status save_npy(const std::string& path, const NpyArray& array) {
  auto bytes = encode_npy(array);
  if (!bytes.ok()) return bytes.status();
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) return absl::InvalidArgumentError(StrCat(path, ": cannot open for writing"));
  out.write(bytes->data(), static_cast<std::streamsize>(bytes->size()));
  out.close();
  if (!out) return absl::InternalError(StrCat(path, ": write failed"));
  return absl::OkStatus();
}

absl::Status save_npy(const std::string& path, const float* data,
                      const std::vector<std::int64_t>& shape) {
  return save_typed(path, data, shape, NpyDtype::kFloat32);
}
absl::Status save_npy(const std::string& path, const double* data,
                      const std::vector<std::int64_t>& shape) {
  return save_typed(path, data, shape, NpyDtype::kFloat64);
}
absl::Status save_npy(const std::string& path, const std::int64_t* data,
                      const std::vector<std::int64_t>& shape) {
  return save_typed(path, data, shape, NpyDtype::kInt64);
}

}  // namespace autorig::io
