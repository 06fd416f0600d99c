// A mesh over the server's max_message_bytes cannot go in a Predict; `rigctl predict` then
// sends it the way that streams: uploaded as a one-file dataset (UploadDataset, in chunks,
// up to max_upload_bytes), rigged by a batch-prediction job on that reference, and the job's
// result archive downloaded and unpacked into the same outputs a Predict would have written
// (the rigged GLB / FBX, the competition npy layout).  The job's dataset and the job itself
// are deleted afterwards.
#pragma once

#include "client/service_client.h"

#include <string>

namespace autorig::client {

struct ReferenceOutputs {
  std::string glb_out;  // "" = none; ".fbx" = an FBX
  std::string npy_out;  // "" = none; a directory
};

// The job id; throws RpcError / CommandError.
std::string predict_by_reference(ServiceClient& client, const std::string& bytes, const std::string& file_name,
                                 const autorig::v1::PredictOptions& options, const ReferenceOutputs& outputs);

}  // namespace autorig::client
