// NumPy .npz archives (a zip of "<key>.npy" members), written; and the competition's
// character file on top of it.
//
// The zip container is core/io/zip_writer.h: members stored, or deflated when that is
// smaller; fixed timestamps, so equal content gives equal bytes; no zip64.
//
// The competition's files (its dataset/asset.py loads them with np.load(allow_pickle=True))
// hold, per character with N vertices, F faces and J joints:
//   vertices      (N, 3)     <f4        faces         (F, 3)  <i8
//   joints        (J, 3)     <f4        skin          (N, J)  <f4
//   parents       (J,)       |O         object array: None for the root, else the parent index
//   names         (J,)       <U{max}    matrix_local  (J, 4, 4) <f4  (the joint's bind frame)
// An object array is a pickle; the one written here is byte for byte what numpy 1.24
// writes for np.array([None, 0, 1, …], dtype=object).
#pragma once

#include "core/io/npy.h"
#include "core/io/zip_writer.h"

#include "absl/status/status.h"
#include "absl/status/statusor.h"

#include <Eigen/Core>

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace autorig::io {

using NpzCompression = ZipCompression;

class NpzWriter {
 public:
  explicit NpzWriter(NpzCompression compression = NpzCompression::kStored) : zip_(compression) {}

  // Adds member "<key>.npy".  InvalidArgument for a bad array, an empty or duplicate key.
  absl::Status add(std::string_view key, const NpyArray& array);
  // Adds an already encoded .npy image (e.g. from encode_npy_strings).
  absl::Status add_encoded(std::string_view key, std::string npy_bytes);

  // The archive.  InvalidArgument if a member would need zip64.
  absl::StatusOr<std::string> finish() const { return zip_.finish(); }
  // Streams the archive to a file (no copy of it in memory).
  absl::Status save(const std::string& path) const { return zip_.save(path); }

 private:
  ZipWriter zip_;  // members "<key>.npy"
};

// A 1-D numpy unicode array '<U{n}', n = the longest value in code points (at least 1).
// InvalidArgument for invalid UTF-8.
absl::StatusOr<std::string> encode_npy_strings(const std::vector<std::string>& values);
// A 1-D object array of Python ints and None (nullopt), pickled (protocol 3) as numpy does.
std::string encode_npy_optional_ints(const std::vector<std::optional<std::int64_t>>& values);

// A character in the competition's layout (Eigen shapes; converted to the file's on write).
struct CompetitionCharacter {
  Eigen::Matrix<float, 3, Eigen::Dynamic> vertices;         // 3 × N
  Eigen::Matrix<std::int32_t, 3, Eigen::Dynamic> faces;     // 3 × F
  Eigen::Matrix<float, 3, Eigen::Dynamic> joints;           // 3 × J
  Eigen::MatrixXf skin;                                     // J × N
  std::vector<int> parents;                                 // J, −1 for the root
  std::vector<std::string> names;                           // J
  std::vector<Eigen::Matrix4f> matrix_local;                // J bind frames (world)
};

// InvalidArgument on inconsistent sizes, a face index out of range or a parent that does
// not precede its child (the competition's check_order).
absl::StatusOr<std::string> encode_competition_npz(const CompetitionCharacter& c,
                                                   NpzCompression compression = NpzCompression::kStored);
absl::Status save_competition_npz(const std::string& path, const CompetitionCharacter& c,
                                  NpzCompression compression = NpzCompression::kStored);

}  // namespace autorig::io
