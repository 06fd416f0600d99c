#include "worker/complete_split.h"

#include <absl/strings/str_cat.h>
#include <grpcpp/support/status.h>
#include <google/protobuf/io/coded_stream.h>

#include <stdexcept>

namespace autorig::worker {
namespace {

// Bytes a result adds to a CompletePredictRequest: field tag, length, the message.
std::uint64_t framed_size(const v1::PredictItemResult& r) {
  const std::size_t n = r.ByteSizeLong();
  return 1 + google::protobuf::io::CodedOutputStream::VarintSize64(n) + n;
}

}  // namespace

std::vector<v1::CompletePredictRequest> split_complete_predict(const v1::CompletePredictRequest& request,
                                                               std::uint64_t max_bytes) {
  if (max_bytes < 1024) throw std::invalid_argument("split_complete_predict: max_bytes below 1 KiB");
  v1::CompletePredictRequest head = request;
  head.clear_results();
  const std::uint64_t base = head.ByteSizeLong();
  std::vector<v1::CompletePredictRequest> parts;
  std::uint64_t used = 0;
  auto start_part = [&] {
    parts.push_back(head);
    if (parts.size() > 1) parts.back().clear_compute_seconds();
    used = base;
  };
  start_part();
  for (const v1::PredictItemResult& r : request.results()) {
    const std::uint64_t size = framed_size(r);
    if (base + size > max_bytes) {
      v1::PredictItemResult refused;
      refused.set_request_id(r.request_id());
      refused.set_error_code(static_cast<int>(grpc::StatusCode::RESOURCE_EXHAUSTED));
      refused.set_error_message(absl::StrCat(
          "the answer is ", r.ByteSizeLong(), " bytes, more than the server's message limit of ", max_bytes,
          " (ask for less: a smaller skin_top_k, no return_glb; or raise rig-server --max-message-bytes)"));
      if (used + framed_size(refused) > max_bytes) start_part();
      used += framed_size(refused);
      *parts.back().add_results() = std::move(refused);
      continue;
    }
    if (used + size > max_bytes) start_part();
    used += size;
    *parts.back().add_results() = r;
  }
  return parts;
}

}  // namespace autorig::worker
