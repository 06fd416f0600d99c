#include "client/predict_by_reference.h"

#include "client/artifact_commands.h"
#include "client/job_commands.h"
#include "client/job_watch.h"
#include "client/predict_job_command.h"
#include "client/predict_output.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>

namespace autorig::client {
namespace {

namespace fs = std::filesystem;
namespace v1 = autorig::v1;

// A scratch directory removed on every way out.
struct Scratch {
  fs::path dir;
  Scratch() {
    std::string tmpl = (fs::temp_directory_path() / "rigctl-predict-XXXXXX").string();
    if (::mkdtemp(tmpl.data()) == nullptr) throw CommandError(exit_code::kFailure, "cannot create a temporary directory");
    dir = tmpl;
  }
  ~Scratch() {
    std::error_code ec;
    fs::remove_all(dir, ec);
  }
};

void best_effort_delete(ServiceClient& client, const std::string& job_id, const std::string& dataset_id) {
  v1::DeleteJobRequest job;
  job.set_job_id(job_id);
  v1::DeleteJobResponse ignored_job;
  auto ctx = client.context();
  (void)client.stub().DeleteJob(ctx.get(), job, &ignored_job);
  v1::DeleteArtifactRequest dataset;
  dataset.set_artifact_id(dataset_id);
  v1::DeleteArtifactResponse ignored_dataset;
  auto ctx2 = client.context();
  (void)client.stub().DeleteArtifact(ctx2.get(), dataset, &ignored_dataset);
}

}  // namespace

std::string predict_by_reference(ServiceClient& client, const std::string& bytes, const std::string& file_name,
                                 const v1::PredictOptions& options, const ReferenceOutputs& outputs) {
  Scratch scratch;
  const fs::path input = scratch.dir / fs::path(file_name).filename();
  write_bytes(input.string(), bytes);
  const v1::Artifact dataset = upload_dataset(client, input.string());
  fs::remove(input);

  v1::SubmitJobRequest request;
  request.set_idempotency_key(random_idempotency_key("rigctl-predict-"));
  v1::BatchPredictJobSpec& spec = *request.mutable_spec()->mutable_batch_predict();
  spec.set_dataset_id(dataset.id());
  *spec.mutable_options() = options;
  const bool fbx = fs::path(outputs.glb_out).extension() == ".fbx";
  if (!outputs.glb_out.empty()) spec.mutable_options()->set_return_glb(true);
  if (fbx) spec.mutable_options()->set_output_format(v1::OUTPUT_FORMAT_FBX);
  const std::string job_id = submit_job(client, request).job_id();
  const v1::Job end = watch_job(client, job_id, WatchOptions{}, [](const v1::JobEvent&) {}).job;
  if (end.state() != v1::JOB_STATE_SUCCEEDED)
    throw CommandError(exit_code::kJobNotSucceeded, "the batch job " + job_id + " that rigs " + file_name + " ended " +
                                                  v1::JobState_Name(end.state()) + ": " + end.error());
  const v1::Artifact* result = result_artifact(end);
  if (result == nullptr) throw CommandError(exit_code::kFailure, "the batch job " + job_id + " has no result archive");
  const fs::path archive = scratch.dir / "results.zip", unpacked = scratch.dir / "results";
  download_artifact(client, result->id(), archive.string());
  unpack_archive(archive.string(), unpacked.string());

  // The archive holds <stem>/… (the npy layout), <stem>.glb or .fbx, and results.json.
  bool rigged_file = false, layout = false;
  for (const auto& entry : fs::directory_iterator(unpacked)) {
    const fs::path& p = entry.path();
    if (entry.is_directory() && !outputs.npy_out.empty()) {
      fs::create_directories(outputs.npy_out);
      for (const auto& member : fs::directory_iterator(p))
        fs::copy_file(member.path(), fs::path(outputs.npy_out) / member.path().filename(),
                      fs::copy_options::overwrite_existing);
      layout = true;
    } else if ((p.extension() == ".glb" || p.extension() == ".fbx") && !outputs.glb_out.empty()) {
      fs::copy_file(p, outputs.glb_out, fs::copy_options::overwrite_existing);
      rigged_file = true;
    }
  }
  if ((!outputs.glb_out.empty() && !rigged_file) || (!outputs.npy_out.empty() && !layout))
    throw CommandError(exit_code::kFailure, "the batch job " + job_id + "'s results miss " + file_name +
                                                " (see results.json of artifact " + result->id() + ")");
  best_effort_delete(client, job_id, dataset.id());
  return job_id;
}

}  // namespace autorig::client
