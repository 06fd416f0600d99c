#include "server/server.h"

#include "server/change_feed.h"
#include "server/metrics_interceptor.h"
#include "server/rig_service.h"
#include "server/service_context.h"
#include "server/status_macros.h"
#include "server/worker_service.h"

#include <absl/strings/str_cat.h>
#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/health_check_service_interface.h>
#include <grpcpp/security/server_credentials.h>
#include <prometheus/exposer.h>
#include "server/log_format.h"

#include <spdlog/spdlog.h>

#include <fstream>
#include <mutex>
#include <sstream>

namespace autorig::server {
namespace fs = std::filesystem;
namespace v1 = ::autorig::v1;
namespace {

absl::StatusOr<std::string> read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat("cannot read ", path));
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

// "127.0.0.1:50051", "localhost:0", "[::1]:50051", a unix socket: reachable from this host only.
bool is_loopback_address(const std::string& listen) {
  if (listen.rfind("unix:", 0) == 0) return true;
  const std::size_t colon = listen.rfind(':');
  const std::string host = colon == std::string::npos ? listen : listen.substr(0, colon);
  return host == "localhost" || host == "[::1]" || host.rfind("127.", 0) == 0;
}

// Written to a temporary name and renamed, so a reader never sees a half-written port.
absl::Status write_port_file(const std::string& path, int port) {
  if (path.empty()) return absl::OkStatus();
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::trunc);
    out << port << "\n";
    if (!out) return absl::InternalError(absl::StrCat("cannot write ", tmp));
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot rename ", tmp, " to ", path, ": ", ec.message()));
  return absl::OkStatus();
}

}  // namespace

struct RigServer::Parts {
  ServerOptions options;
  SystemClock system_clock;
  const Clock* clock = nullptr;
  std::unique_ptr<IdGenerator> ids;
  TokenSet tokens, worker_tokens;
  std::unique_ptr<ArtifactFiles> files;
  std::unique_ptr<JobStore> store;
  std::unique_ptr<Retention> retention;
  std::unique_ptr<ModelCatalog> catalog;
  ServerMetrics metrics;
  std::unique_ptr<LeaseManager> leases;
  std::unique_ptr<WorkerRegistry> workers;
  std::unique_ptr<WorkDispatcher> dispatcher;
  EventHub hub;
  // Job changes handled off the committing thread (declared after the store: stops first).
  std::unique_ptr<ChangeFeed> changes;
  std::unique_ptr<TaskPool> decode_pool;
  StreamTimer stream_timer;  // outlives the services' streams (grpc_server is destroyed first)
  sandbox::SandboxLimits import_sandbox;
  std::atomic<bool> draining{false};
  std::unique_ptr<RigServiceImpl> rig_service;
  std::unique_ptr<WorkerServiceImpl> worker_service;
  std::unique_ptr<grpc::Server> grpc_server;
  std::unique_ptr<prometheus::Exposer> exposer;
  int port = 0, metrics_port = 0;
  std::once_flag shutdown_once;

  void on_job_changed(const std::string& job_id) {
    hub.notify(job_id);
    if (absl::StatusOr<std::map<int, std::int64_t>> counts = store->count_by_state(); counts.ok())
      metrics.jobs_by_state(*counts);
    absl::StatusOr<v1::Job> job = store->get(job_id);
    if (!job.ok()) return;
    if (job->state() != v1::JOB_STATE_RUNNING) metrics.job_stopped(job_id);
    if (job->state() == v1::JOB_STATE_QUEUED && dispatcher) dispatcher->jobs_changed();
  }
};

RigServer::RigServer(std::unique_ptr<Parts> parts) : parts_(std::move(parts)) {}

RigServer::~RigServer() { shutdown(); }

absl::StatusOr<std::unique_ptr<RigServer>> RigServer::start(const ServerOptions& options, const Clock* clock) {
  AR_RETURN_IF_ERROR(validate_config(options.config));
  auto p = std::make_unique<Parts>();
  p->options = options;
  const ServerConfig& config = p->options.config;
  p->clock = clock != nullptr ? clock : &p->system_clock;
  p->hub.set_limits(static_cast<std::size_t>(config.max_watchers_per_job), static_cast<std::size_t>(config.max_watchers),
                    static_cast<std::size_t>(config.max_watchers_per_peer));
  p->ids = options.seed != 0 ? std::make_unique<IdGenerator>(options.seed) : std::make_unique<IdGenerator>();
  if (!options.tokens_file.empty()) {
    AR_ASSIGN_OR_RETURN(p->tokens, TokenSet::load(options.tokens_file));
  }
  // A studio's token must not drive WorkerService (a worker reads every caller's meshes and
  // answers for them): with --tokens, the workers' credential is a separate file.
  if (options.tokens_file.empty() && !options.allow_open && !is_loopback_address(options.listen))
    return absl::InvalidArgumentError(absl::StrCat(
        "listening on ", options.listen, " without --tokens: anyone who reaches it could drive the workers; give "
        "--tokens and --worker-tokens, listen on loopback, or pass --allow-open"));
  if (!options.tokens_file.empty() && options.worker_tokens_file.empty())
    return absl::InvalidArgumentError(
        "--tokens needs --worker-tokens FILE too: studio tokens do not authenticate workers");
  if (!options.worker_tokens_file.empty()) {
    AR_ASSIGN_OR_RETURN(p->worker_tokens, TokenSet::load(options.worker_tokens_file));
  }

  std::error_code ec;
  fs::create_directories(options.data_dir, ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create data directory ", options.data_dir.string(), ": ", ec.message()));
  AR_ASSIGN_OR_RETURN(p->files, ArtifactFiles::open(options.data_dir));
  AR_ASSIGN_OR_RETURN(p->store, JobStore::open(options.data_dir / "autorig.db", *p->clock, *p->ids));
  p->retention = std::make_unique<Retention>(*p->store, *p->files, *p->clock, config, &p->metrics);
  AR_RETURN_IF_ERROR(p->retention->collect_orphans().status());
  p->catalog = std::make_unique<ModelCatalog>(*p->store, *p->files, *p->ids);
  AR_RETURN_IF_ERROR(p->catalog->load(options.models_dir));
  p->leases = std::make_unique<LeaseManager>(*p->store, *p->clock, Millis(config.lease_timeout_ms),
                                             Millis(config.max_job_runtime_ms));
  AR_RETURN_IF_ERROR(p->leases->recover());
  p->workers = std::make_unique<WorkerRegistry>(*p->clock, *p->ids, Millis(config.lease_timeout_ms));
  p->dispatcher = std::make_unique<WorkDispatcher>(config, *p->clock, *p->ids, *p->leases, *p->workers, *p->catalog,
                                                   &p->metrics);
  Parts* raw = p.get();
  p->changes = std::make_unique<ChangeFeed>([raw](const std::string& job_id) { raw->on_job_changed(job_id); });
  p->store->set_listener([raw](const std::string& job_id) { raw->changes->post(job_id); });
  if (absl::StatusOr<std::map<int, std::int64_t>> counts = p->store->count_by_state(); counts.ok())
    p->metrics.jobs_by_state(*counts);
  p->import_sandbox.helper = options.import_helper.empty() ? sandbox::default_import_helper() : options.import_helper;
  p->import_sandbox.timeout = Millis(config.import_timeout_ms);
  p->import_sandbox.memory_bytes = config.import_memory_bytes;
  if (p->import_sandbox.helper.empty())
    spdlog::warn("event=import_helper_missing formats=fbx,dae,ply,stl note=\"rig-import not found: these formats are refused\"");
  p->decode_pool = std::make_unique<TaskPool>(static_cast<int>(config.decode_threads), config.decode_queue_depth,
                                              config.decode_queue_bytes);

  ServiceContext ctx{config,         *p->clock,     *p->ids,       *p->store,      *p->files,
                     *p->retention,  *p->catalog,   *p->leases,    *p->workers,    *p->dispatcher,
                     p->hub,         p->metrics,    *p->decode_pool, p->stream_timer, p->import_sandbox,
                     p->tokens,      p->worker_tokens, p->draining};
  p->rig_service = std::make_unique<RigServiceImpl>(ctx);
  p->worker_service = std::make_unique<WorkerServiceImpl>(ctx);

  std::shared_ptr<grpc::ServerCredentials> credentials = grpc::InsecureServerCredentials();
  if (!options.tls_cert_file.empty()) {
    AR_ASSIGN_OR_RETURN(std::string cert, read_text(options.tls_cert_file));
    AR_ASSIGN_OR_RETURN(std::string key, read_text(options.tls_key_file));
    grpc::SslServerCredentialsOptions ssl;
    ssl.pem_key_cert_pairs.push_back({key, cert});
    credentials = grpc::SslServerCredentials(ssl);
  }
  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  builder.AddListeningPort(options.listen, credentials, &p->port);
  builder.SetMaxReceiveMessageSize(static_cast<int>(config.max_message_bytes));
  builder.SetMaxSendMessageSize(static_cast<int>(config.max_message_bytes));
  grpc::ResourceQuota quota("rig-server");
  quota.Resize(static_cast<std::size_t>(config.grpc_memory_bytes));
  builder.SetResourceQuota(quota);
  builder.AddChannelArgument(GRPC_ARG_MAX_CONCURRENT_STREAMS, static_cast<int>(config.max_streams_per_connection));
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIME_MS, static_cast<int>(config.keepalive_time_ms));
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, static_cast<int>(config.keepalive_timeout_ms));
  builder.RegisterService(p->rig_service.get());
  builder.RegisterService(p->worker_service.get());
  std::vector<std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface>> interceptors;
  interceptors.push_back(std::make_unique<MetricsInterceptorFactory>(p->metrics));
  builder.experimental().SetInterceptorCreators(std::move(interceptors));
  p->grpc_server = builder.BuildAndStart();
  if (p->grpc_server == nullptr || p->port == 0)
    return absl::UnavailableError(absl::StrCat("cannot listen on ", options.listen));
  p->grpc_server->GetHealthCheckService()->SetServingStatus(true);
  p->dispatcher->start();
  p->retention->start();

  if (!options.metrics_listen.empty()) {
    try {
      p->exposer = std::make_unique<prometheus::Exposer>(options.metrics_listen, 2);
    } catch (const std::exception& e) {
      p->grpc_server->Shutdown();
      p->dispatcher->stop();
      return absl::UnavailableError(absl::StrCat("cannot serve metrics on ", options.metrics_listen, ": ", e.what()));
    }
    p->exposer->RegisterCollectable(p->metrics.registry());
    const std::vector<int> ports = p->exposer->GetListeningPorts();
    p->metrics_port = ports.empty() ? 0 : ports.front();
  }
  AR_RETURN_IF_ERROR(write_port_file(options.port_file, p->port));
  AR_RETURN_IF_ERROR(write_port_file(options.metrics_port_file, p->metrics_port));
  spdlog::info("event=server_started listen={} port={} metrics_port={} data={} tls={} auth={} worker_auth={} config={}",
               options.listen, p->port, p->metrics_port, options.data_dir.string(), !options.tls_cert_file.empty(),
               p->tokens.enabled(), p->worker_tokens.enabled(), config_to_json(config));
  return std::unique_ptr<RigServer>(new RigServer(std::move(p)));
}

void RigServer::shutdown() {
  Parts& p = *parts_;
  std::call_once(p.shutdown_once, [&p] {
    const ServerConfig& config = p.options.config;
    spdlog::info("event=shutdown_started queued={} in_flight={}", p.dispatcher->queued(), p.dispatcher->in_flight());
    p.grpc_server->GetHealthCheckService()->SetServingStatus(false);
    p.draining = true;
    const bool drained = p.dispatcher->drain(Millis(config.drain_timeout_ms));
    spdlog::info("event=drain_done drained={} queued={} in_flight={}", drained, p.dispatcher->queued(),
                 p.dispatcher->in_flight());
    p.hub.shutdown();
    p.dispatcher->stop();
    spdlog::info("event=shutdown_step step=dispatcher_stopped");
    p.grpc_server->Shutdown(std::chrono::system_clock::now() + Millis(config.shutdown_grace_ms));
    p.grpc_server->Wait();
    spdlog::info("event=shutdown_step step=grpc_stopped");
    p.decode_pool->stop();
    p.retention->stop();
    p.changes->stop();
    p.exposer.reset();
    spdlog::info("event=shutdown_step step=metrics_stopped");
    spdlog::info("event=shutdown_complete");
  });
}

int RigServer::port() const { return parts_->port; }
int RigServer::metrics_port() const { return parts_->metrics_port; }
JobStore& RigServer::store() { return *parts_->store; }
WorkDispatcher& RigServer::dispatcher() { return *parts_->dispatcher; }
LeaseManager& RigServer::leases() { return *parts_->leases; }
ServerMetrics& RigServer::metrics() { return parts_->metrics; }

}  // namespace autorig::server
