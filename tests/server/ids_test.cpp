// Ids (server/ids.h): production ids from the CSPRNG are unguessable, i.e. not the seeded
// generator's stream for any seed a test could try; seeded ids repeat for reproducible tests.
#include "server/ids.h"

#include <gtest/gtest.h>

#include <set>

namespace autorig::server {
namespace {

TEST(IdGenerator, ProductionIdsAreRandomHexAndDistinct) {
  IdGenerator a, b;
  std::set<std::string> seen;
  for (int i = 0; i < 1000; ++i) {
    const std::string id = a.next("lease", 2);
    ASSERT_EQ(id.size(), 6u + 32u);
    EXPECT_EQ(id.find_first_not_of("0123456789abcdef", 6), std::string::npos) << id;
    EXPECT_TRUE(seen.insert(id).second) << id;
  }
  EXPECT_NE(a.next("x"), b.next("x")) << "two generators do not share a stream";
  // The seeded generator with seed 0 (an unset seed) or 1 does not predict them.
  IdGenerator s0(0), s1(1);
  const std::string next = a.next("job");
  EXPECT_NE(next, s0.next("job"));
  EXPECT_NE(next, s1.next("job"));
}

TEST(IdGenerator, SeededIdsRepeat) {
  IdGenerator a(42), b(42);
  EXPECT_EQ(a.next("job", 2), b.next("job", 2));
}

}  // namespace
}  // namespace autorig::server
