#include "core/io/npz_writer.h"

#include "core/io/little_endian.h"

#include "absl/strings/str_cat.h"

#include <limits>

namespace autorig::io {
namespace {

using absl::StrCat;

// An .npy image with numpy's own header layout: the dict, spaces, '\n', padded so the data
// starts at a multiple of 64 (numpy adds a full 64 when already aligned).
std::string npy_image(std::string_view descr, const std::vector<std::int64_t>& shape,
                      std::string_view data) {
  std::string dims = "(";
  for (std::size_t i = 0; i < shape.size(); ++i) absl::StrAppend(&dims, i ? ", " : "", shape[i]);
  dims += shape.size() == 1 ? ",)" : ")";
  const std::string dict = StrCat("{'descr': '", std::string(descr), "', 'fortran_order': False, 'shape': ", dims, ", }");
  const std::size_t hlen = dict.size() + 1;
  const std::size_t pad = 64 - (10 + hlen) % 64;
  std::string out = "\x93NUMPY";
  out.push_back('\x01');
  out.push_back('\x00');
  put16(out, static_cast<std::uint32_t>(hlen + pad));
  out += dict;
  out.append(pad, ' ');
  out.push_back('\n');
  out.append(data);
  return out;
}

// Decodes UTF-8 to code points; false on malformed input.
bool utf8_to_ucs4(std::string_view s, std::vector<std::uint32_t>* out) {
  out->clear();
  for (std::size_t i = 0; i < s.size();) {
    const auto c = static_cast<unsigned char>(s[i]);
    const int extra = c < 0x80 ? 0 : (c >> 5) == 6 ? 1 : (c >> 4) == 14 ? 2 : (c >> 3) == 30 ? 3 : -1;
    if (extra < 0) return false;
    std::uint32_t cp = extra == 0 ? c : c & (0x3F >> extra);
    for (int k = 1; k <= extra; ++k) {
      if (i + k >= s.size()) return false;
      const auto cc = static_cast<unsigned char>(s[i + k]);
      if ((cc >> 6) != 2) return false;
      cp = (cp << 6) | (cc & 0x3F);
    }
    out->push_back(cp);
    i += static_cast<std::size_t>(extra) + 1;
  }
  return true;
}

// A C-order .npy image of `count` elements of T (little-endian host, as x86 and ARM are).
template <class T>
std::string c_image(std::string_view descr, const std::vector<std::int64_t>& shape, const T* data,
                    std::size_t count) {
  return npy_image(descr, shape, std::string_view(reinterpret_cast<const char*>(data), count * sizeof(T)));
}

}  // namespace

absl::Status NpzWriter::add(std::string_view key, const NpyArray& array) {
  auto bytes = encode_npy(array);
  if (!bytes.ok()) return bytes.status();
  return add_encoded(key, *std::move(bytes));
}

absl::Status NpzWriter::add_encoded(std::string_view key, std::string npy_bytes) {
  if (key.empty()) return absl::InvalidArgumentError("npz: empty member key");
  const std::string name = std::string(key) + ".npy";
  if (zip_.contains(name)) return absl::InvalidArgumentError(StrCat("npz: duplicate member '", std::string(key), "'"));
  return zip_.add(name, std::move(npy_bytes));
}

absl::StatusOr<std::string> encode_npy_strings(const std::vector<std::string>& values) {
  std::vector<std::vector<std::uint32_t>> decoded(values.size());
  std::size_t width = 1;
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (!utf8_to_ucs4(values[i], &decoded[i]))
      return absl::InvalidArgumentError(StrCat("npz: string ", i, " is not valid UTF-8"));
    width = std::max(width, decoded[i].size());
  }
  std::string data;
  data.reserve(values.size() * width * 4);
  for (const auto& cps : decoded)
    for (std::size_t k = 0; k < width; ++k) put32(data, k < cps.size() ? cps[k] : 0);
  return npy_image(StrCat("<U", width), {static_cast<std::int64_t>(values.size())}, data);
}

std::string encode_npy_optional_ints(const std::vector<std::optional<std::int64_t>>& values) {
  // pickle protocol 3 of numpy.core.multiarray._reconstruct(ndarray, (0,), b'b') with state
  // (1, (n,), dtype('O8'), False, [values…]); memo slots as numpy 1.24 numbers them.
  std::string p = "\x80\x03";
  int memo = 0;
  auto put = [&] {
    p.push_back('q');
    p.push_back(static_cast<char>(memo++));
  };
  auto integer = [&](std::int64_t v) {
    if (v >= 0 && v < 256) {
      p.push_back('K');
      p.push_back(static_cast<char>(v));
    } else if (v >= 0 && v < 65536) {
      p.push_back('M');
      put16(p, static_cast<std::uint32_t>(v));
    } else if (v >= std::numeric_limits<std::int32_t>::min() && v <= std::numeric_limits<std::int32_t>::max()) {
      p.push_back('J');
      put32(p, static_cast<std::uint32_t>(static_cast<std::int32_t>(v)));
    } else {  // LONG1: 8 little-endian two's-complement bytes
      p += "\x8a\x08";
      for (int b = 0; b < 8; ++b) p.push_back(static_cast<char>((static_cast<std::uint64_t>(v) >> (8 * b)) & 0xFF));
    }
  };
  auto unicode = [&](std::string_view s) {
    p.push_back('X');
    put32(p, static_cast<std::uint32_t>(s.size()));
    p += s;
  };
  p += "cnumpy.core.multiarray\n_reconstruct\n";
  put();
  p += "cnumpy\nndarray\n";
  put();
  integer(0);
  p.push_back('\x85');  // TUPLE1
  put();
  p += "C\x01" "b";     // SHORT_BINBYTES b'b'
  put();
  p.push_back('\x87');  // TUPLE3
  put();
  p.push_back('R');     // REDUCE
  put();
  p.push_back('(');     // MARK: the state tuple
  integer(1);
  integer(static_cast<std::int64_t>(values.size()));
  p.push_back('\x85');
  put();
  p += "cnumpy\ndtype\n";
  put();
  unicode("O8");
  put();
  p += "\x89\x88\x87";  // False, True, TUPLE3
  put();
  p.push_back('R');
  put();
  p.push_back('(');     // dtype state (3, '|', None, None, None, -1, -1, 63)
  integer(3);
  unicode("|");
  put();
  p += "NNN";
  integer(-1);
  integer(-1);
  integer(63);
  p.push_back('t');
  put();
  p.push_back('b');     // BUILD
  p.push_back('\x89');  // fortran_order False
  p.push_back(']');     // EMPTY_LIST
  put();
  if (!values.empty()) {
    p.push_back('(');
    for (const auto& v : values) {
      if (v) integer(*v);
      else p.push_back('N');
    }
    p.push_back('e');   // APPENDS
  }
  p.push_back('t');
  put();
  p.push_back('b');
  p.push_back('.');
  return npy_image("|O", {static_cast<std::int64_t>(values.size())}, p);
}

namespace {

absl::StatusOr<NpzWriter> competition_writer(const CompetitionCharacter& c, NpzCompression compression) {
  const Eigen::Index N = c.vertices.cols(), F = c.faces.cols(), J = c.joints.cols();
  if (c.skin.rows() != J || c.skin.cols() != N)
    return absl::InvalidArgumentError(StrCat("npz: skin is ", c.skin.rows(), "x", c.skin.cols(),
                                             ", expected ", J, "x", N, " (joints x vertices)"));
  if (static_cast<Eigen::Index>(c.parents.size()) != J || static_cast<Eigen::Index>(c.names.size()) != J ||
      static_cast<Eigen::Index>(c.matrix_local.size()) != J)
    return absl::InvalidArgumentError(StrCat("npz: parents, names and matrix_local need ", J, " entries"));
  for (Eigen::Index j = 0; j < J; ++j) {
    const int p = c.parents[static_cast<std::size_t>(j)];
    if (j == 0 ? p != -1 : (p < 0 || p >= j))
      return absl::InvalidArgumentError(StrCat("npz: parent of joint ", j, " is ", p,
                                               " (the root must be joint 0 and parents must precede)"));
  }
  if (F > 0 && (c.faces.minCoeff() < 0 || c.faces.maxCoeff() >= N))
    return absl::InvalidArgumentError("npz: face index out of range");

  NpzWriter w(compression);
  const Eigen::Matrix<std::int64_t, 3, Eigen::Dynamic> faces = c.faces.cast<std::int64_t>();
  std::vector<float> locals(static_cast<std::size_t>(J) * 16);
  for (Eigen::Index j = 0; j < J; ++j)  // C order: [j][row][col]
    Eigen::Map<Eigen::Matrix<float, 4, 4, Eigen::RowMajor>>(locals.data() + 16 * j) =
        c.matrix_local[static_cast<std::size_t>(j)];
  std::vector<std::optional<std::int64_t>> parents;
  for (const int p : c.parents) parents.push_back(p < 0 ? std::nullopt : std::optional<std::int64_t>(p));
  auto names = encode_npy_strings(c.names);
  if (!names.ok()) return names.status();

  // Eigen's column-major 3 × N is numpy's C-order (N, 3); J × N is (N, J).
  const auto n = [](Eigen::Index x) { return static_cast<std::size_t>(x); };
  for (auto st : {
           w.add_encoded("vertices", c_image("<f4", {N, 3}, c.vertices.data(), n(3 * N))),
           w.add_encoded("faces", c_image("<i8", {F, 3}, faces.data(), n(3 * F))),
           w.add_encoded("joints", c_image("<f4", {J, 3}, c.joints.data(), n(3 * J))),
           w.add_encoded("skin", c_image("<f4", {N, J}, c.skin.data(), n(N * J))),
           w.add_encoded("parents", encode_npy_optional_ints(parents)),
           w.add_encoded("names", *std::move(names)),
           w.add_encoded("matrix_local", c_image("<f4", {J, 4, 4}, locals.data(), locals.size())),
       })
    if (!st.ok()) return st;
  return w;
}

}  // namespace

absl::StatusOr<std::string> encode_competition_npz(const CompetitionCharacter& c, NpzCompression compression) {
  auto w = competition_writer(c, compression);
  if (!w.ok()) return w.status();
  return w->finish();
}

absl::Status save_competition_npz(const std::string& path, const CompetitionCharacter& c,
                                  NpzCompression compression) {
  auto w = competition_writer(c, compression);
  if (!w.ok()) return w.status();
  return w->save(path);
}

}  // namespace autorig::io
