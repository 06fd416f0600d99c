#include "worker/batch_predict_job.h"

#include "core/io/zip_writer.h"
#include "core/mesh/gltf_rig_export.h"
#include "core/mesh/import.h"
#include "core/mesh/self_contained.h"
#include "proto/convert/predict_layout.h"
#include "worker/status_text.h"

#include <absl/strings/str_cat.h>
#include <absl/strings/str_replace.h>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace autorig::worker {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

bool is_mesh_file(const std::string& name) {
  if (name.empty() || name.front() == '.') return false;  // hidden files, "._x.glb" resource forks
  const std::string ext = lower(fs::path(name).extension().string());
  if (ext.size() < 2) return false;
  const auto& known = mesh::supported_extensions();
  return std::find(known.begin(), known.end(), ext.substr(1)) != known.end();
}

absl::StatusOr<std::string> read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat("cannot read ", path));
  std::ostringstream bytes;
  bytes << in.rdbuf();
  return bytes.str();
}

// One input file of the job and what became of it (a line of results.json).
struct MeshOutcome {
  std::string file, stem;
  absl::Status status;
  std::int64_t vertices = 0;
  double seconds = 0;
  std::string skeleton_model_id, skin_model_id;
  std::vector<std::string> outputs;  // archive members
};

json results_json(const v1::JobLease& lease, const std::vector<MeshOutcome>& outcomes,
                  const std::vector<std::string>& skipped, int failed) {
  const v1::BatchPredictJobSpec& spec = lease.job().spec().batch_predict();
  json files = json::array();
  for (const MeshOutcome& o : outcomes) {
    json f = {{"file", o.file},
              {"status", o.status.ok() ? std::string("ok") : absl::StatusCodeToString(o.status.code())},
              {"vertices", o.vertices},
              {"seconds", o.seconds}};
    if (!o.status.ok()) f["message"] = std::string(o.status.message());
    if (o.status.ok()) {
      f["stem"] = o.stem;
      f["outputs"] = o.outputs;
      f["skeleton_model_id"] = o.skeleton_model_id;
      f["skin_model_id"] = o.skin_model_id;
    }
    files.push_back(std::move(f));
  }
  return {{"job_id", lease.job().id()},
          {"dataset_id", spec.dataset_id()},
          {"skeleton_model_id", lease.models().skeleton_model_id()},
          {"skin_model_id", lease.models().skin_model_id()},
          {"meshes", outcomes.size()},
          {"failed", failed},
          {"files", files},
          {"skipped", skipped}};
}

// Removes the job's working directory however the run ends.
struct ScratchDir {
  fs::path path;
  ~ScratchDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

}  // namespace

std::vector<std::string> list_mesh_files(const std::string& dir, std::vector<std::string>* skipped) {
  std::vector<std::string> meshes;
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    if (!it->is_regular_file(ec)) continue;
    const std::string name = it->path().filename().string();
    if (is_mesh_file(name)) meshes.push_back(name);
    else if (skipped != nullptr) skipped->push_back(name);
  }
  std::sort(meshes.begin(), meshes.end());
  if (skipped != nullptr) std::sort(skipped->begin(), skipped->end());
  return meshes;
}

std::string result_stem(const std::string& file_name, TakenStems& taken) {
  std::string stem = fs::path(file_name).stem().string();
  std::replace(stem.begin(), stem.end(), '\\', '_');
  std::replace(stem.begin(), stem.end(), '\0', '_');
  if (stem.empty() || stem == "." || stem == ".." || !io::check_zip_member_name(stem).ok()) stem = "mesh";
  // "a.glb" and "a.vrm": the second is "a.vrm" (its whole name), then numbered.
  std::string candidate = stem;
  if (taken.names.count(candidate) > 0) {
    candidate = file_name;
    std::replace(candidate.begin(), candidate.end(), '\\', '_');
    int& n = taken.next_number.try_emplace(stem, 2).first->second;
    while (taken.names.count(candidate) > 0 || !io::check_zip_member_name(candidate).ok())
      candidate = absl::StrCat(stem, "-", n++);
  }
  taken.names.insert(candidate);
  return candidate;
}

void run_batch_predict(const v1::JobLease& lease, const BatchPredictOptions& options, BatchJobContext& ctx) {
  const auto t_start = Clock::now();
  const v1::Job& job = lease.job();
  const std::string& lease_id = lease.lease_id();
  const auto mark_if_lost = [&](const absl::Status& s, const char* call) {
    if (s.code() == absl::StatusCode::kAborted || s.code() == absl::StatusCode::kNotFound) {
      if (!ctx.lease->lost())
        spdlog::warn("event=batch_job_lease_lost job={} lease={} call={} error=\"{}\"", job.id(), lease_id, call,
                     status_text(s));
      ctx.lease->mark_lost();
    } else if (!s.ok()) {
      spdlog::warn("event=batch_job_call_failed job={} lease={} call={} code={} error=\"{}\"", job.id(), lease_id,
                   call, static_cast<int>(s.code()), status_text(s));
    }
  };
  const auto finish = [&](v1::JobState state, const std::string& error, const std::vector<std::string>& artifacts,
                          const std::map<std::string, double>& metrics) {
    if (ctx.lease->lost()) {
      spdlog::warn("event=batch_job_abandoned job={} lease={} reason=lease_lost", job.id(), lease_id);
      return;
    }
    v1::FinishJobRequest request;
    request.set_lease_id(lease_id);
    request.set_state(state);
    request.set_error(error);
    for (const std::string& a : artifacts) request.add_artifact_ids(a);
    request.mutable_metrics()->insert(metrics.begin(), metrics.end());
    const absl::Status s = ctx.finish(request);
    if (s.ok())
      spdlog::info("event=batch_job_finished job={} lease={} state={} artifacts={} error=\"{}\"", job.id(), lease_id,
                   v1::JobState_Name(state), artifacts.size(), error);
    else
      spdlog::warn("event=batch_job_finish_failed job={} lease={} state={} code={} error=\"{}\"", job.id(), lease_id,
                   v1::JobState_Name(state), static_cast<int>(s.code()), status_text(s));
  };
  const auto fail = [&](const std::string& error) {
    spdlog::warn("event=batch_job_failed job={} lease={} error=\"{}\"", job.id(), lease_id, error);
    finish(v1::JOB_STATE_FAILED, error, {}, {});
  };
  if (!job.spec().has_batch_predict()) return fail("the lease is not a batch prediction job");
  const v1::BatchPredictJobSpec& spec = job.spec().batch_predict();
  const v1::JobModels& models = lease.models();
  spdlog::info("event=batch_job_started job={} lease={} attempt={} dataset={} skeleton={} skin={}", job.id(), lease_id,
               job.attempt(), spec.dataset_id(), models.skeleton_model_id(), models.skin_model_id());
  if (models.skeleton_model_id().empty() && models.skin_model_id().empty())
    return fail("the lease names no models: the server could not resolve the job's models (see its log)");

  // 1. The dataset, unpacked into the job's scratch directory.
  ScratchDir scratch{fs::path(options.cache_dir) / "jobs" / job.id() / lease_id};
  std::error_code ec;
  fs::remove_all(scratch.path, ec);
  absl::StatusOr<FetchedArtifact> fetched = ctx.fetch(spec.dataset_id());
  if (!fetched.ok()) return fail(absl::StrCat("dataset ", spec.dataset_id(), ": ", fetched.status().message()));
  const fs::path mesh_dir = scratch.path / "meshes";
  {
    absl::StatusOr<std::string> bytes = read_file(fetched->path);
    if (!bytes.ok()) return fail(std::string(bytes.status().message()));
    absl::StatusOr<int> unpacked = unpack_dataset(*bytes, fetched->name, mesh_dir.string(), options.unpack);
    if (!unpacked.ok()) return fail(absl::StrCat("dataset ", spec.dataset_id(), ": ", unpacked.status().message()));
  }
  std::vector<std::string> skipped;
  const std::vector<std::string> files = list_mesh_files(mesh_dir.string(), &skipped);
  if (files.empty()) {
    std::string known;
    for (const std::string& e : mesh::supported_extensions()) absl::StrAppend(&known, known.empty() ? "" : ", ", ".", e);
    return fail(absl::StrCat("dataset ", spec.dataset_id(), " (", fetched->name, ") holds no mesh files (", known,
                             "); ", skipped.size(), " other file(s)"));
  }
  std::vector<MeshOutcome> outcomes(files.size());
  TakenStems stems;
  for (std::size_t i = 0; i < files.size(); ++i) {
    outcomes[i].file = files[i];
    outcomes[i].stem = result_stem(files[i], stems);
  }
  spdlog::info("event=batch_job_meshes job={} lease={} meshes={} skipped={} chunk={}", job.id(), lease_id,
               files.size(), skipped.size(), options.max_batch_size);

  // 2.–3. Chunk by chunk.
  io::ZipWriter zip(io::ZipCompression::kDeflated);
  const std::size_t chunk = std::max<std::uint32_t>(options.max_batch_size, 1);
  std::size_t done = 0;
  int failed = 0;
  const auto stop_requested = [&] { return ctx.lease->lost() || ctx.lease->cancel_requested() || ctx.shutdown->requested(); };
  for (std::size_t c = 0; done < files.size() && !stop_requested(); ++c) {
    const std::size_t begin = done, end = std::min(files.size(), begin + chunk);
    v1::PredictBatch batch;
    batch.set_batch_id(absl::StrCat(job.id(), "/", c));
    batch.set_skeleton_model_id(models.skeleton_model_id());
    batch.set_skeleton_artifact_id(models.skeleton_artifact_id());
    batch.set_skin_model_id(models.skin_model_id());
    batch.set_skin_artifact_id(models.skin_artifact_id());
    std::vector<std::size_t> outcome_of;  // per batch item
    std::vector<mesh::Matrix3Xf> vertices;  // per batch item, 3 × V in the mesh's units
    for (std::size_t i = begin; i < end; ++i) {
      MeshOutcome& o = outcomes[i];
      const auto t0 = Clock::now();
      // With a GLB asked for, the mesh is read as it will be rigged: self-contained (a .gltf
      // packed, OBJ/FBX/DAE converted keeping their materials), the scene exporter's input.
      std::string source_file;
      absl::StatusOr<mesh::RiggedAsset> asset = absl::UnknownError("not read");
      if (spec.options().return_glb()) {
        absl::StatusOr<mesh::SelfContained> file = mesh::read_self_contained((mesh_dir / o.file).string(), options.import);
        if (file.ok()) {
          asset = mesh::import_asset_bytes(file->bytes, file->format_hint, options.import, o.file);
          if (mesh::is_gltf_family(file->bytes)) source_file = std::move(file->bytes);
        } else {
          asset = file.status();
        }
      } else {
        asset = mesh::import_asset((mesh_dir / o.file).string(), options.import);
      }
      o.seconds = seconds_since(t0);
      if (!asset.ok()) {
        // As the server answers Predict: an unsupported format stays UNIMPLEMENTED, anything
        // else the importer says is a bad file.
        // The message names the file as the dataset does, not by this worker's scratch path.
        const std::string message =
            absl::StrReplaceAll(asset.status().message(), {{mesh_dir.string() + "/", ""}});
        o.status = asset.status().code() == absl::StatusCode::kUnimplemented ? absl::UnimplementedError(message)
                                                                             : absl::InvalidArgumentError(message);
        continue;
      }
      o.vertices = asset->vertex_count();
      v1::PredictItem* item = batch.add_items();
      item->set_request_id(absl::StrCat(job.id(), "/", o.file));
      item->mutable_mesh()->mutable_vertices()->Assign(asset->vertices.data(),
                                                       asset->vertices.data() + asset->vertices.size());
      item->mutable_mesh()->mutable_faces()->Assign(asset->faces.data(), asset->faces.data() + asset->faces.size());
      *item->mutable_options() = spec.options();
      if (!source_file.empty()) {  // the GLB is the file's own scene (worker_service.proto)
        item->mutable_source_file()->set_data(std::move(source_file));
        item->mutable_source_file()->set_format_hint("glb");
      }
      outcome_of.push_back(i);
      vertices.push_back(std::move(asset->vertices));
    }
    if (batch.items_size() > 0) {
      const v1::CompletePredictRequest complete = ctx.compute(batch);
      for (std::size_t k = 0; k < outcome_of.size(); ++k) {
        MeshOutcome& o = outcomes[outcome_of[k]];
        if (k >= static_cast<std::size_t>(complete.results_size())) {
          o.status = absl::InternalError("the pool returned no result for this mesh");
          continue;
        }
        const v1::PredictItemResult& r = complete.results(static_cast<int>(k));
        if (r.error_code() != 0) {
          o.status = absl::Status(static_cast<absl::StatusCode>(r.error_code()), r.error_message());
          continue;
        }
        const v1::PredictResponse& response = r.response();
        o.seconds += response.timings().compute_seconds();
        o.skeleton_model_id = response.model().skeleton_model_id();
        o.skin_model_id = response.model().skin_model_id();
        absl::StatusOr<convert::CompetitionLayout> layout = convert::competition_layout(response, vertices[k]);
        absl::StatusOr<std::vector<std::pair<std::string, std::string>>> npy =
            absl::InternalError("no layout");
        if (layout.ok()) npy = convert::encode_competition_layout(*layout);
        else npy = layout.status();
        if (!npy.ok()) {
          o.status = absl::InternalError(absl::StrCat("the prediction does not fit the mesh: ", npy.status().message()));
          continue;
        }
        std::vector<std::pair<std::string, std::string>> members = std::move(*npy);
        if (spec.options().return_glb() && spec.options().output_format() == v1::OUTPUT_FORMAT_FBX)
          members.emplace_back(".fbx", response.fbx());
        else if (spec.options().return_glb())
          members.emplace_back(".glb", response.glb());
        for (auto& [name, bytes] : members) {
          const std::string member = name[0] == '.' ? o.stem + name : absl::StrCat(o.stem, "/", name);
          if (absl::Status s = zip.add(member, std::move(bytes)); !s.ok()) {
            o.status = absl::InternalError(s.message());
            break;
          }
          o.outputs.push_back(member);
        }
      }
    }
    done = end;
    failed = static_cast<int>(std::count_if(outcomes.begin(), outcomes.begin() + static_cast<std::ptrdiff_t>(done),
                                            [](const MeshOutcome& o) { return !o.status.ok(); }));
    spdlog::info("event=batch_job_chunk job={} lease={} chunk={} items={} meshes_done={} meshes_total={} failed={}",
                 job.id(), lease_id, c, end - begin, done, files.size(), failed);
    if (!ctx.lease->lost()) {
      v1::ReportJobEventsRequest report;
      report.set_lease_id(lease_id);
      v1::MetricsEvent* m = report.add_events()->mutable_metrics();
      m->set_scope("step");
      m->set_step(static_cast<std::int64_t>(done));
      (*m->mutable_values())["steps"] = static_cast<double>(files.size());
      (*m->mutable_values())["meshes_done"] = static_cast<double>(done);
      (*m->mutable_values())["meshes_failed"] = failed;
      v1::Progress* p = report.mutable_progress();
      p->set_step(static_cast<std::int64_t>(done));
      p->set_steps(static_cast<std::int64_t>(files.size()));
      (*p->mutable_metrics())["meshes_done"] = static_cast<double>(done);
      (*p->mutable_metrics())["meshes_failed"] = failed;
      mark_if_lost(ctx.sink->report(report), "ReportJobEvents");
    }
  }
  if (ctx.lease->lost()) {
    spdlog::warn("event=batch_job_abandoned job={} lease={} reason=lease_lost meshes_done={}", job.id(), lease_id, done);
    return;
  }
  if (ctx.lease->cancel_requested()) {
    spdlog::info("event=batch_job_cancelled job={} lease={} meshes_done={}", job.id(), lease_id, done);
    return finish(v1::JOB_STATE_CANCELLED, absl::StrCat("cancelled after ", done, " of ", files.size(), " meshes"), {},
                  {});
  }
  if (ctx.shutdown->requested()) {
    // Nothing is reported: the lease expires and the next attempt starts from scratch.
    spdlog::info("event=batch_job_interrupted job={} lease={} meshes_done={} note=\"shutting down; the job restarts "
                 "from scratch on its next attempt\"",
                 job.id(), lease_id, done);
    return;
  }

  // 4. Every mesh failed: FAILED with the first error; otherwise the archive.
  if (failed == static_cast<int>(outcomes.size())) {
    const MeshOutcome& first = outcomes.front();
    return fail(absl::StrCat("every mesh failed (", outcomes.size(), "); the first, ", first.file, ": ",
                             absl::StatusCodeToString(first.status.code()), ": ", first.status.message()));
  }
  if (absl::Status s = zip.add("results.json", results_json(lease, outcomes, skipped, failed).dump(2) + "\n"); !s.ok())
    return fail(std::string(s.message()));
  const fs::path archive = scratch.path / "results.zip";
  if (absl::Status s = zip.save(archive.string()); !s.ok()) return fail(std::string(s.message()));
  v1::JobArtifactHeader header;
  header.set_lease_id(lease_id);
  header.set_kind("result");
  header.set_name(absl::StrCat(job.id(), "-results.zip"));
  header.set_step(static_cast<std::int64_t>(done));
  absl::StatusOr<v1::Artifact> artifact = ctx.sink->upload(header, archive.string());
  if (!artifact.ok()) {
    mark_if_lost(artifact.status(), "UploadJobArtifact");
    if (ctx.lease->lost()) {
      spdlog::warn("event=batch_job_abandoned job={} lease={} reason=lease_lost", job.id(), lease_id);
      return;
    }
    return fail(absl::StrCat("the result archive did not reach the server: ", artifact.status().message()));
  }
  const double seconds = seconds_since(t_start);
  spdlog::info("event=batch_job_uploaded job={} lease={} artifact={} bytes={} meshes={} failed={} seconds={:.2f}",
               job.id(), lease_id, artifact->id(), artifact->bytes(), outcomes.size(), failed, seconds);
  finish(v1::JOB_STATE_SUCCEEDED, "", {artifact->id()},
         {{"meshes", static_cast<double>(outcomes.size())}, {"failed", static_cast<double>(failed)}, {"seconds", seconds}});
}

}  // namespace autorig::worker
