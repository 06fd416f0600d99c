// The competition .npz reader on files numpy wrote (tests/fixtures/npz, from
// tests/mesh/make_npz_fixtures.py), and on damaged ones.
#include "core/mesh/import.h"
#include "core/mesh/npy_object.h"
#include "core/mesh/npz_import.h"
#include "core/mesh/pickle_reader.h"
#include "core/mesh/zip_reader.h"

#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

namespace autorig::mesh {
namespace {

using namespace std::string_view_literals;

std::string fixture(const std::string& name) {
  std::ifstream in(std::string(AUTORIG_FIXTURE_DIR) + "/npz/" + name, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

void expect_box_rig(const RiggedAsset& a) {
  ASSERT_EQ(a.vertex_count(), 8);
  ASSERT_EQ(a.face_count(), 12);
  EXPECT_EQ(a.format, "npz");
  EXPECT_FLOAT_EQ(a.vertices(0, 7), 1.0f);
  EXPECT_EQ(a.faces(1, 0), 2);
  ASSERT_EQ(a.bones.size(), 3u);
  EXPECT_EQ(a.bones[0].name, "hips");
  EXPECT_EQ(a.bones[2].name, "chest");
  EXPECT_EQ(a.bones[0].parent, -1);
  EXPECT_EQ(a.bones[2].parent, 1);
  EXPECT_FLOAT_EQ(a.bones[1].bind_world(1, 3), 0.5f);
  ASSERT_EQ(a.skin.rows(), 3);
  EXPECT_FLOAT_EQ(a.skin(0, 0), 1.0f);   // vertex 0 is at y = 0
  EXPECT_FLOAT_EQ(a.skin(2, 2), 0.75f);  // vertex 2 is at y = 1
}

TEST(NpzImport, StoredMembersWithPickledParents) {
  auto a = import_npz(fixture("rig_stored.npz"), "rig_stored.npz");
  ASSERT_TRUE(a.ok()) << a.status();
  expect_box_rig(*a);
}

TEST(NpzImport, DeflatedMembersWithIntParentsAndMatrixLocal) {
  auto a = import_npz(fixture("rig_deflated.npz"), "rig_deflated.npz");
  ASSERT_TRUE(a.ok()) << a.status();
  expect_box_rig(*a);
  EXPECT_FLOAT_EQ(a->bones[2].bind_world(1, 3), 1.0f);
}

TEST(NpzImport, ObjectArraysOfNumpyScalarsAndStrings) {
  auto a = import_npz(fixture("rig_object_scalars.npz"), "rig_object_scalars.npz");
  ASSERT_TRUE(a.ok()) << a.status();
  expect_box_rig(*a);
}

TEST(NpzImport, GeometryOnlyAndDispatchByMagic) {
  auto a = import_asset_bytes(fixture("mesh_only.npz"), "");
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_EQ(a->vertex_count(), 8);
  EXPECT_FALSE(a->rigged());
}

TEST(NpzImport, CorruptionIsDetected) {
  const std::string good = fixture("rig_deflated.npz");
  // A flipped byte inside the deflated data: either zlib or the CRC must notice.
  std::string flipped = good;
  flipped[200] = static_cast<char>(flipped[200] ^ 0x40);
  EXPECT_FALSE(import_npz(flipped, "flipped.npz").ok());
  // Truncation removes the central directory.
  auto cut = import_npz(std::string_view(good).substr(0, good.size() / 2), "cut.npz");
  ASSERT_FALSE(cut.ok());
  EXPECT_NE(std::string(cut.status().message()).find("end-of-central-directory"), std::string::npos) << cut.status();
  for (std::size_t n = 0; n < good.size(); n += 13) (void)import_npz(std::string_view(good).substr(0, n), "cut.npz");
  for (std::size_t at = 0; at < good.size(); at += 5) {
    std::string bad = good;
    bad[at] = static_cast<char>(bad[at] ^ 0x21);
    (void)import_npz(bad, "flip.npz");  // must not crash
  }
}

TEST(NpzImport, StoredMemberCrcMismatch) {
  std::string s = fixture("mesh_only.npz");
  const auto at = s.find("\x93NUMPY");  // first member's data (stored)
  ASSERT_NE(at, std::string::npos);
  s[at + 200] = static_cast<char>(s[at + 200] ^ 1);
  auto r = import_npz(s, "crc.npz");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(std::string(r.status().message()).find("CRC-32 mismatch"), std::string::npos) << r.status();
}

TEST(NpzImport, LimitsApply) {
  ImportLimits few;
  few.max_vertices = 4;
  auto r = import_npz(fixture("rig_stored.npz"), "rig.npz", few);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(std::string(r.status().message()).find("8 vertices exceed the limit of 4"), std::string::npos) << r.status();
  ImportLimits tiny;
  tiny.max_decoded_bytes = 64;
  EXPECT_FALSE(import_npz(fixture("rig_deflated.npz"), "rig.npz", tiny).ok());
}

TEST(NpyObject, UnicodeStrings) {
  std::string npy(std::string_view("\x93NUMPY\x01\x00", 8));
  std::string header = "{'descr': '<U3', 'fortran_order': False, 'shape': (2,), }";
  while ((10 + header.size() + 1) % 64) header.push_back(' ');
  header.push_back('\n');
  npy.push_back(static_cast<char>(header.size() & 0xFF));
  npy.push_back(static_cast<char>(header.size() >> 8));
  npy += header;
  const char32_t text[] = {U'a', U'b', 0, U'\u00e9', U'x', U'y'};
  npy.append(reinterpret_cast<const char*>(text), sizeof(text));
  auto s = read_npy_strings(npy, "names");
  ASSERT_TRUE(s.ok()) << s.status();
  ASSERT_EQ(s->size(), 2u);
  EXPECT_EQ((*s)[0], "ab");
  EXPECT_EQ((*s)[1], "\xC3\xA9xy");
  npy.pop_back();
  EXPECT_FALSE(read_npy_strings(npy, "names").ok());
}

TEST(PickleReader, RejectsWhatItDoesNotKnowAndNeverExecutes) {
  // "cos\nsystem\n(S'echo hi'\ntR." — protocol 0 os.system call: GLOBAL and REDUCE are
  // recorded, STRING (S) is not supported, so this is an error and nothing runs.
  EXPECT_FALSE(Pickle::parse("cos\nsystem\n(S'echo hi'\ntR.", "evil").ok());
  // A binary REDUCE of a GLOBAL is just a record.
  auto p = Pickle::parse("cos\nsystem\nX\x07\x00\x00\x00" "echo hi\x85R."sv, "inert");
  ASSERT_TRUE(p.ok()) << p.status();
  EXPECT_EQ(p->root().kind, PickleNode::Kind::kReduce);
  EXPECT_FALSE(Pickle::parse("K\x01", "no stop").ok());
  EXPECT_FALSE(Pickle::parse("a.", "underflow").ok());
  EXPECT_FALSE(Pickle::parse("h\x05.", "bad memo").ok());
  // A list appended to itself: harmless in the arena.
  EXPECT_TRUE(Pickle::parse("]q\x00h\x00" "a."sv, "self").ok());
}

// Opcodes that push without making a node (MARK, DUP, GET) and PUT's memo are bounded like
// the nodes: a few MB of them would otherwise grow the stacks by 8 bytes a byte.
TEST(PickleReader, StacksAndMemoAreBounded) {
  const auto expect_refused = [](const std::string& text, const char* what, const char* needle) {
    const auto p = Pickle::parse(text, what);
    ASSERT_FALSE(p.ok()) << what;
    EXPECT_NE(std::string(p.status().message()).find(needle), std::string::npos) << p.status();
  };
  expect_refused(std::string(std::size_t{3} << 20, '('), "marks", "a stack deeper than");
  expect_refused("N" + std::string(std::size_t{3} << 20, '2'), "dups", "a stack deeper than");
  std::string puts = "N";
  for (std::uint32_t k = 0; k < (3u << 20) / 2; ++k) {
    puts += 'r';  // LONG_BINPUT k: a memo entry, no push
    for (int b = 0; b < 4; ++b) puts += static_cast<char>((k >> (8 * b)) & 0xff);
  }
  expect_refused(puts, "memo", "memo entries");
}

}  // namespace
}  // namespace autorig::mesh
