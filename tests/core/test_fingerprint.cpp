// rafare/core/fingerprint: FNV-1a 64 as published (the offset basis for the
// empty string, the reference vectors for "a" and "foobar").
#include <gtest/gtest.h>

#include "rafare/core/fingerprint.h"

TEST(Fingerprint, IsFnv1a64) {
  EXPECT_EQ(rafare::fingerprint(""), "cbf29ce484222325");
  EXPECT_EQ(rafare::fingerprint("a"), "af63dc4c8601ec8c");
  EXPECT_EQ(rafare::fingerprint("foobar"), "85944171f73967e8");
  EXPECT_NE(rafare::fingerprint(std::string("a\0b", 3)), rafare::fingerprint("ab"));
}
