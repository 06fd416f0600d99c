// RigService: Predict and the model calls.
#include "server/rig_service.h"

#include "server/grpc_status.h"
#include "server/mesh_validation.h"

#include "server/log_format.h"

#include <spdlog/spdlog.h>

#include <absl/strings/str_cat.h>

#include <exception>
#include <mutex>
#include <new>

namespace autorig::server {
namespace v1 = ::autorig::v1;
namespace {

// One Predict call.  Until decoding ends the reactor (and with it the request) must stay
// alive, so a cancel that arrives meanwhile is only noted and answered by the decoder.
class PredictReactor final : public grpc::ServerUnaryReactor {
 public:
  explicit PredictReactor(std::shared_ptr<PendingPredict> pending) : pending_(std::move(pending)) {}

  void OnCancel() override {
    {
      std::lock_guard lock(mu_);
      if (decoding_) {
        cancelled_ = true;
        return;
      }
    }
    auto pending = pending_;  // keeps it alive if Finish deletes this reactor inline
    pending->complete(grpc::Status::CANCELLED);
  }
  void OnDone() override { delete this; }

  // Called by the decoder when it no longer reads the request; true if the call was
  // cancelled meanwhile.
  bool end_decoding() {
    std::lock_guard lock(mu_);
    decoding_ = false;
    return cancelled_;
  }

 private:
  std::shared_ptr<PendingPredict> pending_;
  std::mutex mu_;
  bool decoding_ = true;
  bool cancelled_ = false;
};

}  // namespace

grpc::ServerUnaryReactor* finish_unary(grpc::CallbackServerContext* context, const grpc::Status& status) {
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  reactor->Finish(status);
  return reactor;
}

std::string peer_of(const grpc::CallbackServerContext* context) { return context->peer(); }

grpc::ServerUnaryReactor* RigServiceImpl::Predict(grpc::CallbackServerContext* context,
                                                  const v1::PredictRequest* request, v1::PredictResponse* response) {
  const ServiceContext& ctx = ctx_;
  auto pending = std::make_shared<PendingPredict>();
  pending->received = ctx.clock.now();
  pending->deadline = std::min(context->deadline(), pending->received + Millis(ctx.config.predict_timeout_ms));
  const std::string request_id = request->request_id().empty() ? ctx.ids.next("req") : request->request_id();
  auto* reactor = new PredictReactor(pending);
  const Clock& clock = ctx.clock;
  const TimePoint received = pending->received;
  pending->reply = [reactor, response, request_id, received, &clock](const grpc::Status& status,
                                                                     v1::PredictResponse&& result) {
    const double total = seconds_between(received, clock.now());
    if (status.ok()) {
      spdlog::info("event=predict_done request={} code=OK batch_size={} queue_s={:.4f} compute_s={:.4f} total_s={:.4f}",
                   request_id, result.batch_size(), result.timings().queue_seconds(),
                   result.timings().compute_seconds(), total);
      *response = std::move(result);
    } else {
      spdlog::info("event=predict_done request={} code={} total_s={:.4f} error=\"{}\"", request_id,
                   static_cast<int>(status.error_code()), total, status.error_message());
    }
    reactor->Finish(status);
  };
  if (ctx.draining.load()) {
    reactor->end_decoding();
    pending->complete(grpc::Status(grpc::StatusCode::UNAVAILABLE, "server is draining; retry on another server"));
    return reactor;
  }
  const auto request_bytes = static_cast<std::int64_t>(request->ByteSizeLong());
  spdlog::info("event=predict_received request={} peer={} bytes={}", request_id, context->peer(), request_bytes);
  const bool posted = ctx.decode_pool.try_post([ctx, pending, reactor, request, request_id] {
    const TimePoint start = ctx.clock.now();
    if (pending->deadline <= start) {  // waited out its deadline in the decode queue: not decoded
      const bool cancelled = reactor->end_decoding();
      pending->complete(cancelled ? grpc::Status::CANCELLED
                                  : grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED,
                                                 "deadline passed while waiting for a decode thread"));
      return;
    }
    // No exception leaves a decode thread (it would end the process): a stray one is this
    // request's error.
    absl::StatusOr<DecodedPredict> decoded = absl::InternalError("decoding the mesh failed");
    try {
      decoded = decode_predict_request(*request, ctx.config, &ctx.import_sandbox);
    } catch (const std::bad_alloc&) {
      decoded = absl::ResourceExhaustedError("decoding the mesh ran out of memory");
    } catch (const std::exception& e) {
      decoded = absl::InternalError(absl::StrCat("decoding the mesh failed: ", e.what()));
    }
    if (decoded.status().code() == absl::StatusCode::kInternal ||
        decoded.status().code() == absl::StatusCode::kResourceExhausted)
      spdlog::error("event=decode_failed request={} error=\"{}\"", request_id, std::string(decoded.status().message()));
    const bool cancelled = reactor->end_decoding();  // *request is not read after this
    if (cancelled) {
      pending->complete(grpc::Status::CANCELLED);
      return;
    }
    if (!decoded.ok()) {
      pending->complete(to_grpc(decoded.status()));
      return;
    }
    const TimePoint now = ctx.clock.now();
    pending->item = std::move(decoded->item);
    pending->item.set_request_id(request_id);
    pending->warnings = std::move(decoded->warnings);
    pending->decode_seconds = seconds_between(start, now);
    pending->enqueued = now;
    if (pending->deadline <= now) {
      pending->complete(grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED, "deadline passed while decoding the mesh"));
      return;
    }
    if (absl::Status s = ctx.dispatcher.submit(pending); !s.ok()) pending->complete(to_grpc(s));
  }, request_bytes);
  if (!posted) {
    reactor->end_decoding();
    const auto [tasks, bytes] = ctx.decode_pool.load();
    pending->complete(grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                                   absl::StrCat("the decode queue is full (", tasks, " requests, ", bytes,
                                                " bytes waiting; decode_queue_depth ", ctx.config.decode_queue_depth,
                                                ", decode_queue_bytes ", ctx.config.decode_queue_bytes,
                                                "); retry later")));
  }
  return reactor;
}

grpc::ServerUnaryReactor* RigServiceImpl::ListModels(grpc::CallbackServerContext* context,
                                                     const v1::ListModelsRequest*, v1::ListModelsResponse* response) {
  absl::StatusOr<std::vector<v1::ModelInfo>> models = ctx_.catalog.list();
  if (!models.ok()) return finish_unary(context, to_grpc(models.status()));
  for (auto& m : *models) *response->add_models() = std::move(m);
  return finish_unary(context, grpc::Status::OK);
}

grpc::ServerUnaryReactor* RigServiceImpl::SetServingModel(grpc::CallbackServerContext* context,
                                                          const v1::SetServingModelRequest* request,
                                                          v1::SetServingModelResponse* response) {
  if (absl::Status s = ctx_.tokens.check(*context); !s.ok()) return finish_unary(context, to_grpc(s));
  absl::StatusOr<v1::ModelVersion> serving =
      ctx_.catalog.set_serving(request->skeleton_model_id(), request->skin_model_id());
  if (!serving.ok()) return finish_unary(context, to_grpc(serving.status()));
  spdlog::info("event=serving_model_set skeleton={} skin={} peer={}", serving->skeleton_model_id(),
               serving->skin_model_id(), context->peer());
  *response->mutable_serving() = std::move(*serving);
  return finish_unary(context, grpc::Status::OK);
}

}  // namespace autorig::server
