// core/io/zip_writer.h: archives read back by core/mesh/zip_reader.h, member names checked.
#include "core/io/zip_writer.h"

#include "core/mesh/zip_reader.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

namespace autorig::io {
namespace {

std::string repetitive(std::size_t n) {
  std::string s;
  for (std::size_t i = 0; i < n; ++i) s.push_back(static_cast<char>('a' + i % 7));
  return s;
}

std::string binary_bytes() {
  std::string s;
  for (int i = 0; i < 256; ++i) s.push_back(static_cast<char>(i));
  return s;
}

void expect_round_trip(ZipCompression compression) {
  ZipWriter zip(compression);
  ASSERT_TRUE(zip.add("results.json", "{\"ok\": true}\n").ok());
  ASSERT_TRUE(zip.add("hero/predict_skin.npy", repetitive(10'000)).ok());
  ASSERT_TRUE(zip.add("hero.glb", binary_bytes()).ok());
  ASSERT_TRUE(zip.add("empty.txt", "").ok());
  EXPECT_EQ(zip.size(), 4u);
  absl::StatusOr<std::string> bytes = zip.finish();
  ASSERT_TRUE(bytes.ok()) << bytes.status();
  absl::StatusOr<mesh::ZipReader> reader = mesh::ZipReader::open(*bytes, "test.zip");
  ASSERT_TRUE(reader.ok()) << reader.status();
  ASSERT_EQ(reader->members().size(), 4u);
  const std::vector<std::pair<std::string, std::string>> expected = {{"results.json", "{\"ok\": true}\n"},
                                                                     {"hero/predict_skin.npy", repetitive(10'000)},
                                                                     {"hero.glb", binary_bytes()},
                                                                     {"empty.txt", ""}};
  for (std::size_t i = 0; i < expected.size(); ++i) {
    EXPECT_EQ(reader->members()[i].name, expected[i].first);
    absl::StatusOr<std::string> member = reader->extract(i, 1 << 20);
    ASSERT_TRUE(member.ok()) << member.status();
    EXPECT_EQ(*member, expected[i].second) << expected[i].first;
  }
  // The repetitive member is deflated only when asked (and smaller that way).
  EXPECT_EQ(reader->members()[1].method, compression == ZipCompression::kDeflated ? 8 : 0);
  if (compression == ZipCompression::kDeflated) {
    EXPECT_LT(reader->members()[1].compressed_size, 10'000u);
  }
}

TEST(ZipWriter, StoredRoundTripThroughTheReader) { expect_round_trip(ZipCompression::kStored); }
TEST(ZipWriter, DeflatedRoundTripThroughTheReader) { expect_round_trip(ZipCompression::kDeflated); }

TEST(ZipWriter, EqualContentGivesEqualBytesAndSaveWritesThem) {
  ZipWriter a(ZipCompression::kDeflated), b(ZipCompression::kDeflated);
  for (ZipWriter* z : {&a, &b}) {
    ASSERT_TRUE(z->add("x/1.npy", repetitive(500)).ok());
    ASSERT_TRUE(z->add("y.bin", binary_bytes()).ok());
  }
  const std::string bytes = *a.finish();
  EXPECT_EQ(bytes, *b.finish());
  const std::filesystem::path path = std::filesystem::path(::testing::TempDir()) / "zip_writer_test.zip";
  ASSERT_TRUE(a.save(path.string()).ok());
  std::ifstream in(path, std::ios::binary);
  std::ostringstream saved;
  saved << in.rdbuf();
  EXPECT_EQ(saved.str(), bytes);
  std::filesystem::remove(path);
  EXPECT_EQ(a.save("/nonexistent-dir/x.zip").code(), absl::StatusCode::kNotFound);
}

TEST(ZipWriter, MemberNamesMustStayInsideTheArchive) {
  for (const char* good : {"a", "a.glb", "dir/sub/file.npy", "with space.json", "..hidden", "a..b"})
    EXPECT_TRUE(check_zip_member_name(good).ok()) << good;
  for (const char* bad : {"", "/abs", "../up", "a/../b", "a/..", "./a", "a/./b", "a\\b", "dir/", "a//b"}) {
    const absl::Status s = check_zip_member_name(bad);
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << "'" << bad << "'";
  }
  EXPECT_FALSE(check_zip_member_name(std::string("a\0b", 3)).ok());
  EXPECT_FALSE(check_zip_member_name(std::string(70'000, 'x')).ok());
  ZipWriter zip;
  EXPECT_EQ(zip.add("../evil", "x").code(), absl::StatusCode::kInvalidArgument);
  ASSERT_TRUE(zip.add("a/b", "1").ok());
  const absl::Status duplicate = zip.add("a/b", "2");
  EXPECT_EQ(duplicate.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(duplicate.message().find("duplicate"), std::string::npos);
  EXPECT_EQ(zip.size(), 1u);
  EXPECT_TRUE(zip.contains("a/b"));
  EXPECT_FALSE(zip.contains("a"));
}

TEST(ZipWriter, AnEmptyArchiveIsValid) {
  absl::StatusOr<std::string> bytes = ZipWriter().finish();
  ASSERT_TRUE(bytes.ok());
  EXPECT_EQ(bytes->size(), 22u);  // the end-of-central-directory record alone
  absl::StatusOr<mesh::ZipReader> reader = mesh::ZipReader::open(*bytes, "empty.zip");
  ASSERT_TRUE(reader.ok()) << reader.status();
  EXPECT_TRUE(reader->members().empty());
}

}  // namespace
}  // namespace autorig::io
