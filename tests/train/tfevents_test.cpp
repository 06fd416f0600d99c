// TFRecord framing, CRC-32C and the hand-encoded Event protos.
#include "core/train/tfevents.h"

#include <gtest/gtest.h>

namespace autorig::train {
namespace {

TEST(TfEvents, Crc32cKnownVectors) {
  EXPECT_EQ(crc32c("123456789"), 0xE3069283u);  // the CRC-32C check value
  EXPECT_EQ(crc32c(""), 0u);
  EXPECT_EQ(crc32c(std::string(32, '\0')), 0x8A9136AAu);  // RFC 3720 B.4
}

TEST(TfEvents, RecordFramingAndMask) {
  const std::string rec = tfrecord("abc");
  ASSERT_EQ(rec.size(), 8u + 4u + 3u + 4u);
  EXPECT_EQ(static_cast<unsigned char>(rec[0]), 3);
  const std::uint32_t c = crc32c("abc");
  const std::uint32_t masked = ((c >> 15) | (c << 17)) + 0xa282ead8u;
  EXPECT_EQ(masked_crc32c("abc"), masked);
  auto back = read_tfrecords(rec + tfrecord(""));
  ASSERT_TRUE(back.ok());
  ASSERT_EQ(back->size(), 2u);
  EXPECT_EQ((*back)[0], "abc");
  EXPECT_EQ((*back)[1], "");
  EXPECT_FALSE(read_tfrecords(rec.substr(0, rec.size() - 1)).ok());
}

TEST(TfEvents, ScalarEventRoundTrip) {
  const std::string e = encode_scalar_event(1234.5, 300, {{"train/loss", 0.25}, {"lr", 1e-3}});
  auto d = decode_event(e);
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->wall_time, 1234.5);
  EXPECT_EQ(d->step, 300);
  ASSERT_EQ(d->scalars.size(), 2u);
  EXPECT_EQ(d->scalars.at("train/loss"), 0.25f);
  EXPECT_EQ(d->scalars.at("lr"), 1e-3f);
  // The bytes are the protobuf encoding: field 1 fixed64 (tag 0x09) first.
  EXPECT_EQ(static_cast<unsigned char>(e[0]), 0x09);
  EXPECT_EQ(static_cast<unsigned char>(e[9]), 0x10);  // field 2 varint
  auto v = decode_event(encode_version_event(7));
  ASSERT_TRUE(v.ok());
  EXPECT_EQ(v->file_version, "brain.Event:2");
  EXPECT_FALSE(decode_event(std::string("\x0a\x7f", 2)).ok());  // a length past the end
}

}  // namespace
}  // namespace autorig::train
