#include "server/artifact_files.h"

#include "tests/server/test_dirs.h"

#include <gtest/gtest.h>

#include <fstream>

namespace autorig::server {
namespace {

using testing::TempDir;

TEST(Sha256Test, KnownDigests) {
  EXPECT_EQ(io::sha256_hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(io::sha256_hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  io::Sha256 incremental;
  incremental.update("a");
  incremental.update("bc");
  EXPECT_EQ(incremental.hex_digest(), io::sha256_hex("abc"));
  EXPECT_TRUE(io::is_sha256_hex(io::sha256_hex("x")));
  EXPECT_FALSE(io::is_sha256_hex("abc"));
}

TEST(ArtifactFilesTest, WritesAtomicallyWithChecksum) {
  TempDir dir;
  auto files = ArtifactFiles::open(dir.path());
  ASSERT_TRUE(files.ok());
  auto writer = (*files)->create("art-1", 100);
  ASSERT_TRUE(writer.ok());
  ASSERT_TRUE((*writer)->write("hello ").ok());
  ASSERT_TRUE((*writer)->write("world").ok());
  EXPECT_FALSE(std::filesystem::exists((*files)->path_of("art-1")));  // not before commit
  auto written = (*writer)->commit();
  ASSERT_TRUE(written.ok());
  EXPECT_EQ(written->bytes, 11u);
  EXPECT_EQ(written->sha256, io::sha256_hex("hello world"));
  auto check = (*files)->checksum("art-1");
  ASSERT_TRUE(check.ok());
  EXPECT_EQ(check->sha256, written->sha256);
  EXPECT_TRUE(std::filesystem::is_empty(dir.path() / "tmp"));
}

TEST(ArtifactFilesTest, AnAbandonedWriteLeavesNothingAndLimitsHold) {
  TempDir dir;
  auto files = ArtifactFiles::open(dir.path());
  {
    auto writer = (*files)->create("art-2", 4);
    ASSERT_TRUE((*writer)->write("1234").ok());
    EXPECT_EQ((*writer)->write("5").code(), absl::StatusCode::kResourceExhausted);
  }
  EXPECT_FALSE(std::filesystem::exists((*files)->path_of("art-2")));
  EXPECT_TRUE(std::filesystem::is_empty(dir.path() / "tmp"));
  EXPECT_EQ((*files)->create("../escape", 10).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(ArtifactFilesTest, DetectsACorruptedFile) {
  TempDir dir;
  auto files = ArtifactFiles::open(dir.path());
  auto written = (*files)->write_all("art-3", "payload");
  ASSERT_TRUE(written.ok());
  {
    std::ofstream out((*files)->path_of("art-3"), std::ios::binary | std::ios::trunc);
    out << "paylaod";
  }
  EXPECT_NE((*files)->checksum("art-3")->sha256, written->sha256);
}

TEST(ArtifactFilesTest, OpenClearsLeftoverPartialUploads) {
  TempDir dir;
  std::filesystem::create_directories(dir.path() / "tmp");
  std::ofstream(dir.path() / "tmp" / "x.part") << "half";
  auto files = ArtifactFiles::open(dir.path());
  ASSERT_TRUE(files.ok());
  EXPECT_TRUE(std::filesystem::is_empty(dir.path() / "tmp"));
}

}  // namespace
}  // namespace autorig::server
