// TensorBoard event files without TensorFlow: TFRecord framing and the few fields of the
// Event / Summary protos that scalar curves need, encoded by hand.
//
// TFRecord:  u64 length (LE) · u32 masked_crc32c(length bytes) · data · u32 masked_crc32c(data)
//            masked(c) = ((c >> 15) | (c << 17)) + 0xa282ead8     (CRC-32C, Castagnoli)
// Event (tensorflow/core/util/event.proto):
//   1 wall_time double (fixed64)   2 step int64 (varint)   3 file_version string
//   5 summary Summary
// Summary: 1 value repeated Value;  Value: 1 tag string, 2 simple_value float (fixed32).
// The first record of a file is an Event with file_version "brain.Event:2".
#pragma once

#include <absl/status/statusor.h>

#include <cstdint>
#include <fstream>
#include <map>
#include <string>
#include <string_view>
#include <vector>

namespace autorig::train {

std::uint32_t crc32c(std::string_view bytes);
std::uint32_t masked_crc32c(std::string_view bytes);

// One TFRecord around `data`.
std::string tfrecord(std::string_view data);
// The Event protos of scalar summaries (and the version record).
std::string encode_scalar_event(double wall_time, std::int64_t step,
                                const std::map<std::string, double>& scalars);
std::string encode_version_event(double wall_time);

// Decoding, for tests and tools: the records of a file (DataLoss on a bad CRC or a
// truncated record), and the fields of one Event.
absl::StatusOr<std::vector<std::string>> read_tfrecords(std::string_view bytes);
struct DecodedEvent {
  double wall_time = 0;
  std::int64_t step = 0;
  std::string file_version;
  std::map<std::string, float> scalars;
};
absl::StatusOr<DecodedEvent> decode_event(std::string_view proto);

// Appends events to DIR/events.out.tfevents.<unix seconds>.<host>, flushing each record.
class TfEventWriter {
 public:
  // wall_time: seconds since the epoch of the first record (the file name's timestamp).
  static absl::StatusOr<TfEventWriter> open(const std::string& dir, double wall_time, const std::string& host);
  void write_scalars(double wall_time, std::int64_t step, const std::map<std::string, double>& scalars);
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  std::ofstream out_;
};

}  // namespace autorig::train
