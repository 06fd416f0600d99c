#include "core/io/npy.h"

#include <gtest/gtest.h>
#include <sys/resource.h>

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

namespace autorig::io {
namespace {

using namespace std::string_literals;

std::string temp_path(const std::string& name) {
  return (std::filesystem::temp_directory_path() /
          ("autorig_npy_test_" + std::to_string(::getpid()) + "_" + name))
      .string();
}

// An npy image with a hand-written header (padded to 64 like numpy) and raw data.
std::string make_npy(const std::string& dict, const std::string& data, int major = 1) {
  const std::size_t preamble = major == 1 ? 10 : 12;
  std::string header = dict;
  const std::size_t total = preamble + header.size() + 1;
  header.append((total + 63) / 64 * 64 - total, ' ');
  header.push_back('\n');
  std::string out = "\x93NUMPY"s;
  out.push_back(static_cast<char>(major));
  out.push_back(0);
  for (std::size_t i = 0; i < preamble - 8; ++i)
    out.push_back(static_cast<char>((header.size() >> (8 * i)) & 0xFF));
  return out + header + data;
}

template <class T>
std::string bytes_of(const std::vector<T>& v) {
  return std::string(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
}

// Bytes written by numpy 1.24: np.save(f, np.asfortranarray(np.arange(6, dtype='<i4').reshape(2, 3)))
std::string numpy_fortran_i4() {
  std::string header =
      "{'descr': '<i4', 'fortran_order': True, 'shape': (2, 3), }"s;
  header.append(128 - 10 - header.size() - 1, ' ');
  header.push_back('\n');
  // Fortran storage of [[0,1,2],[3,4,5]]: column by column.
  const std::vector<std::int32_t> data = {0, 3, 1, 4, 2, 5};
  return "\x93NUMPY\x01\x00\x76\x00"s + header + bytes_of(data);
}

TEST(Npy, ReadsNumpyFortranOrder) {
  auto a = parse_npy(numpy_fortran_i4(), "numpy");
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_EQ(a->dtype, NpyDtype::kInt32);
  EXPECT_TRUE(a->fortran_order);
  EXPECT_EQ(a->shape, (std::vector<std::int64_t>{2, 3}));
  auto c = a->to_int64(NpyOrder::kC);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(*c, (std::vector<std::int64_t>{0, 1, 2, 3, 4, 5}));
  EXPECT_EQ(a->to_double(NpyOrder::kFortran), (std::vector<double>{0, 3, 1, 4, 2, 5}));
}

TEST(Npy, EncodesExactlyLikeNumpy) {
  NpyArray a;
  a.dtype = NpyDtype::kInt32;
  a.fortran_order = true;
  a.shape = {2, 3};
  a.data.resize(24);
  const std::vector<std::int32_t> data = {0, 3, 1, 4, 2, 5};
  std::memcpy(a.data.data(), data.data(), 24);
  auto bytes = encode_npy(a);
  ASSERT_TRUE(bytes.ok());
  EXPECT_EQ(*bytes, numpy_fortran_i4());
}

TEST(Npy, ReadsVersion2AndScalars) {
  const std::vector<double> v = {1.5, -2.0};
  auto a = parse_npy(make_npy("{'descr': '<f8', 'fortran_order': False, 'shape': (2,), }",
                              bytes_of(v), 2));
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_EQ(a->to_double(), v);

  const std::vector<double> s = {3.25};
  auto b = parse_npy(make_npy("{'descr': '<f8', 'fortran_order': False, 'shape': (), }", bytes_of(s)));
  ASSERT_TRUE(b.ok()) << b.status();
  EXPECT_TRUE(b->shape.empty());
  EXPECT_EQ(b->size(), 1);
  EXPECT_EQ(b->to_double(), s);

  // Zero-size arrays and double-quoted keys are legal.
  auto c = parse_npy(make_npy("{\"descr\": \"<f4\", \"fortran_order\": False, \"shape\": (0, 3)}", ""));
  ASSERT_TRUE(c.ok()) << c.status();
  EXPECT_EQ(c->size(), 0);
}

template <class T>
void round_trip(const std::vector<T>& values, const std::vector<std::int64_t>& shape,
                NpyDtype dtype, const std::string& name) {
  const std::string path = temp_path(name);
  ASSERT_TRUE(save_npy(path, values.data(), shape).ok());
  auto a = load_npy(path);
  std::remove(path.c_str());
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_EQ(a->dtype, dtype);
  EXPECT_EQ(a->shape, shape);
  EXPECT_FALSE(a->fortran_order);
  ASSERT_EQ(a->data.size(), values.size() * sizeof(T));
  EXPECT_EQ(std::memcmp(a->data.data(), values.data(), a->data.size()), 0);
}

TEST(Npy, RoundTripsTypedWriters) {
  round_trip<float>({1.f, -2.5f, 3e-8f, 4.f, 5.f, 6.f}, {2, 3}, NpyDtype::kFloat32, "f4.npy");
  round_trip<double>({1.0, -2.5, 1e-300, 4.0, 5.0, 6.0, 7.0, 8.0}, {2, 2, 2}, NpyDtype::kFloat64,
                     "f8.npy");
  round_trip<std::int64_t>({-1, 0, (std::int64_t{1} << 62), 7}, {4}, NpyDtype::kInt64, "i8.npy");
  round_trip<double>({42.0}, {}, NpyDtype::kFloat64, "scalar.npy");
}

TEST(Npy, RoundTripsEveryDtypeAndOrder) {
  const std::vector<std::int64_t> shape = {2, 3, 2};
  for (const NpyDtype dt : {NpyDtype::kFloat32, NpyDtype::kFloat64, NpyDtype::kInt32,
                            NpyDtype::kInt64, NpyDtype::kUInt8, NpyDtype::kBool}) {
    for (const bool fortran : {false, true}) {
      NpyArray a;
      a.dtype = dt;
      a.fortran_order = fortran;
      a.shape = shape;
      a.data.resize(12 * a.itemsize());
      // Storage element i holds the value i (bool: i % 2).
      for (std::size_t i = 0; i < 12; ++i) {
        std::uint8_t* p = a.data.data() + i * a.itemsize();
        const auto put = [p]<class T>(T v) { std::memcpy(p, &v, sizeof(T)); };
        switch (dt) {
          case NpyDtype::kFloat32: put(static_cast<float>(i)); break;
          case NpyDtype::kFloat64: put(static_cast<double>(i)); break;
          case NpyDtype::kInt32: put(static_cast<std::int32_t>(i)); break;
          case NpyDtype::kInt64: put(static_cast<std::int64_t>(i)); break;
          case NpyDtype::kUInt8: put(static_cast<std::uint8_t>(i)); break;
          case NpyDtype::kBool: put(static_cast<std::uint8_t>(i % 2)); break;
        }
      }
      const std::string path = temp_path("dtype.npy");
      ASSERT_TRUE(save_npy(path, a).ok());
      auto b = load_npy(path);
      std::remove(path.c_str());
      ASSERT_TRUE(b.ok()) << b.status();
      EXPECT_EQ(b->dtype, dt);
      EXPECT_EQ(b->fortran_order, fortran);
      EXPECT_EQ(b->shape, shape);
      EXPECT_EQ(b->data, a.data);

      // Element (i, j, k) in C order; its storage index depends on the order.
      const auto c = b->to_double(NpyOrder::kC);
      const auto f = b->to_double(NpyOrder::kFortran);
      ASSERT_EQ(c.size(), 12u);
      for (int i = 0; i < 2; ++i)
        for (int j = 0; j < 3; ++j)
          for (int k = 0; k < 2; ++k) {
            const int c_index = (i * 3 + j) * 2 + k;
            const int f_index = i + 2 * (j + 3 * k);
            const int storage = fortran ? f_index : c_index;
            const double expect = dt == NpyDtype::kBool ? storage % 2 : storage;
            EXPECT_EQ(c[c_index], expect);
            EXPECT_EQ(f[f_index], expect);
          }
      const auto fl = b->to_float(NpyOrder::kC);
      const auto in = b->to_int64(NpyOrder::kC);
      ASSERT_TRUE(in.ok());
      for (std::size_t i = 0; i < 12; ++i) {
        EXPECT_EQ(static_cast<double>(fl[i]), c[i]);
        EXPECT_EQ(static_cast<double>((*in)[i]), c[i]);
      }
    }
  }
}

// Converting a large uint8 array (a member that deflates from almost nothing) allocates its
// output only: peak memory ≈ 1 + 4 bytes an element (an index table added 8 more).
TEST(Npy, ConvertingAllocatesOnlyTheOutput) {
  NpyArray a;
  a.dtype = NpyDtype::kUInt8;
  a.fortran_order = true;  // converted to C order: the strided walk
  a.shape = {1 << 12, 1 << 13};
  a.data.assign(std::size_t{1} << 25, 1);  // 32 MiB
  const std::vector<float> f = a.to_float(NpyOrder::kC);
  ASSERT_EQ(f.size(), std::size_t{1} << 25);
  EXPECT_EQ(f.back(), 1.0f);
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  EXPECT_LT(static_cast<std::int64_t>(u.ru_maxrss) * 1024, 250ll << 20) << "32 MiB in, 128 MiB out";
}

TEST(Npy, ToInt64RejectsFractions) {
  const std::vector<double> v = {1.0, 2.5};
  auto a = parse_npy(make_npy("{'descr': '<f8', 'fortran_order': False, 'shape': (2,), }", bytes_of(v)));
  ASSERT_TRUE(a.ok());
  EXPECT_EQ(a->to_int64().status().code(), absl::StatusCode::kInvalidArgument);
}

void expect_invalid(const std::string& bytes, const std::string& fragment) {
  auto a = parse_npy(bytes, "case");
  ASSERT_FALSE(a.ok()) << "accepted: " << fragment;
  EXPECT_EQ(a.status().code(), absl::StatusCode::kInvalidArgument) << a.status();
  EXPECT_NE(a.status().message().find(fragment), std::string::npos)
      << "message '" << a.status().message() << "' lacks '" << fragment << "'";
}

TEST(Npy, RejectsGarbageWithPreciseMessages) {
  const std::string d8 = bytes_of(std::vector<double>{1, 2, 3, 4, 5, 6});
  const auto hdr = [](const std::string& body) { return "{" + body + "}"; };
  expect_invalid("", "bad magic");
  expect_invalid("hello world, not npy", "bad magic");
  expect_invalid("\x93NUMPY\x03\x00\x10\x00\x00\x00"s, "version 3.0");
  expect_invalid("\x93NUMPY\x01\x00\x10"s, "truncated before the header length");
  expect_invalid("\x93NUMPY\x01\x00\xff\xff{}"s, "header length 65535 exceeds");
  expect_invalid("\x93NUMPY\x02\x00\xff\xff\xff\xff{}"s, "header length 4294967295 exceeds");
  expect_invalid(make_npy("[1, 2]", d8), "not a dict");
  expect_invalid(make_npy(hdr("'descr': '>f8', 'fortran_order': False, 'shape': (6,)"), d8),
                 "unsupported dtype '>f8'");
  expect_invalid(make_npy(hdr("'descr': '<c16', 'fortran_order': False, 'shape': (6,)"), d8),
                 "unsupported dtype");
  expect_invalid(make_npy(hdr("'descr': [('a', '<f8')], 'fortran_order': False, 'shape': (6,)"), d8),
                 "structured");
  expect_invalid(make_npy(hdr("'descr': '<f8', 'fortran_order': maybe, 'shape': (6,)"), d8),
                 "True or False");
  expect_invalid(make_npy(hdr("'descr': '<f8', 'fortran_order': False, 'shape': (6)"), d8),
                 "not a tuple");
  expect_invalid(make_npy(hdr("'descr': '<f8', 'fortran_order': False, 'shape': (-6,)"), d8),
                 "non-negative");
  expect_invalid(make_npy(hdr("'descr': '<f8', 'fortran_order': False"), d8), "lacks");
  expect_invalid(make_npy(hdr("'descr': '<f8', 'fortran_order': False, 'shape': (6,), 'x': 1"), d8),
                 "unexpected key 'x'");
  expect_invalid(make_npy(hdr("'descr': '<f8', 'descr': '<f8', 'fortran_order': False, 'shape': (6,)"), d8),
                 "duplicate key 'descr'");
  expect_invalid(make_npy(hdr("'descr': '<f8', 'fortran_order': False, 'shape': (6,)") + " junk", d8),
                 "trailing characters");
  expect_invalid(make_npy("{'descr': '<f8", d8), "unterminated string");
  // A header that lies about the size: more elements than the file holds, or fewer.
  expect_invalid(make_npy(hdr("'descr': '<f8', 'fortran_order': False, 'shape': (7,)"), d8),
                 "needs 56 data bytes, the file has 48 (truncated)");
  expect_invalid(make_npy(hdr("'descr': '<f8', 'fortran_order': False, 'shape': (5,)"), d8),
                 "(trailing bytes)");
  // Absurd shapes are refused before any allocation.
  expect_invalid(make_npy(hdr("'descr': '<f8', 'fortran_order': False, 'shape': (4294967296, 4294967296)"), d8),
                 "too many elements");
  expect_invalid(make_npy(hdr("'descr': '<f8', 'fortran_order': False, 'shape': (99999999999999999999,)"), d8),
                 "too large");
}

TEST(Npy, EveryTruncationAndCorruptionFailsCleanly) {
  const std::vector<double> v = {1, 2, 3, 4, 5, 6};
  const std::string good =
      make_npy("{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3), }", bytes_of(v));
  ASSERT_TRUE(parse_npy(good).ok());
  for (std::size_t n = 0; n < good.size(); ++n) {
    auto a = parse_npy(std::string_view(good).substr(0, n), "cut");
    ASSERT_FALSE(a.ok()) << "accepted a file cut at " << n;
    EXPECT_EQ(a.status().code(), absl::StatusCode::kInvalidArgument);
  }
  // Flip every header byte through a few values: never a crash, either ok or InvalidArgument.
  for (std::size_t i = 0; i < 128; ++i) {
    for (const unsigned char c : {0x00, 0x27, 0x29, 0x2c, 0x39, 0x7b, 0x7d, 0xff}) {
      std::string bad = good;
      bad[i] = static_cast<char>(c);
      auto a = parse_npy(bad, "flip");
      if (!a.ok()) EXPECT_EQ(a.status().code(), absl::StatusCode::kInvalidArgument);
      else EXPECT_EQ(a->data.size(), static_cast<std::size_t>(a->size()) * a->itemsize());
    }
  }
}

TEST(Npy, FileErrors) {
  EXPECT_EQ(load_npy("/nonexistent/dir/x.npy").status().code(), absl::StatusCode::kNotFound);
  const std::vector<double> v = {1, 2};
  EXPECT_FALSE(save_npy("/nonexistent/dir/x.npy", v.data(), {2}).ok());
  EXPECT_FALSE(save_npy(temp_path("neg.npy"), v.data(), {-2}).ok());
  NpyArray a;
  a.shape = {3};
  a.data.resize(8);  // one double for a shape of three
  EXPECT_EQ(encode_npy(a).status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace autorig::io
