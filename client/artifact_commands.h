// Artifacts and models on rig-server:
//   rigctl upload FILE [--name NAME]                 UploadDataset in 1 MiB chunks, with its sha256
//   rigctl download ARTIFACT [-o FILE] [--no-resume] DownloadArtifact in chunks to FILE.part,
//                      resumed by offset after a broken stream or an earlier interrupted run,
//                      checked against the artifact's sha256, then renamed to FILE
//                      (default: the artifact's name in the current directory)
//   rigctl delete-artifact ARTIFACT                  DeleteArtifact
//   rigctl models [--set-skeleton ID] [--set-skin ID]  ListModels / SetServingModel
//   rigctl models --local                            the networks compiled into this rigctl
// Exit statuses: service_client.h.
#pragma once

#include "client/service_client.h"

#include <string>
#include <vector>

namespace autorig::client {

// Uploads one file (a dataset zip or a single character file); returns the artifact.
autorig::v1::Artifact upload_dataset(ServiceClient& client, const std::string& path, const std::string& name = "");

// Downloads `artifact_id` to `path` (resuming `path`.part), verifies its sha256; returns it.
autorig::v1::Artifact download_artifact(ServiceClient& client, const std::string& artifact_id,
                                        const std::string& path, bool resume = true);

int run_upload(const std::vector<std::string>& args);
int run_download(const std::vector<std::string>& args);
int run_delete_artifact(const std::vector<std::string>& args);
int run_models(const std::vector<std::string>& args);

}  // namespace autorig::client
