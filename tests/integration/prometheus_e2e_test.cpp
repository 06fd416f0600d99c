// A real Prometheus (Debian's `prometheus`, deploy/install-deps.sh) scrapes rig-server's
// /metrics every second; after a few Predict calls the expected series are queryable from its
// HTTP API (/api/v1/query): requests by method and code, latency histograms in seconds,
// batch sizes, queue depth, connected workers and ranks, jobs by state.
#include "tests/integration/live_service.h"

#include "client/http_get.h"

#include <gtest/gtest.h>
#include <netinet/in.h>
#include <nlohmann/json.hpp>
#include <sys/socket.h>
#include <unistd.h>

#include <fstream>
#include <thread>

namespace autorig::itest {
namespace {

namespace v1 = autorig::v1;
using Clock = std::chrono::steady_clock;

int free_port() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = 0;
  socklen_t len = sizeof a;
  if (fd < 0 || ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 ||
      ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) != 0)
    throw std::runtime_error("no free port");
  ::close(fd);
  return ntohs(a.sin_port);
}

// The value of the first series of an instant query, once Prometheus has one.
std::optional<double> query(const std::string& prometheus, const std::string& promql) {
  const auto r = client::http_get(prometheus, "/api/v1/query?query=" + client::url_encode(promql), 5);
  if (!r || r->status != 200) return std::nullopt;
  const auto j = nlohmann::json::parse(r->body, nullptr, false);
  if (j.is_discarded() || j.value("status", "") != "success") return std::nullopt;
  const auto& result = j["data"]["result"];
  if (!result.is_array() || result.empty()) return std::nullopt;
  return std::stod(result[0]["value"][1].get<std::string>());
}

std::optional<double> wait_query(const std::string& prometheus, const std::string& promql, double min,
                                 std::chrono::seconds timeout) {
  const auto end = Clock::now() + timeout;
  std::optional<double> v;
  while (Clock::now() < end) {
    v = query(prometheus, promql);
    if (v && *v >= min) return v;
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
  }
  return v;
}

TEST(PrometheusE2E, ScrapesTheServerAndTheExpectedSeriesAreQueryable) {
  LiveService service(LiveServiceOptions{.ranks = 2, .server_flags = {}, .tokens = {}, .name = "prometheus"});
  service.start();

  // Traffic: rigged meshes and a bad one.
  auto c = service.client();
  for (int i = 0; i < 3; ++i) {
    v1::PredictRequest r;
    r.mutable_mesh()->mutable_file()->set_data(box_obj());
    r.mutable_mesh()->mutable_file()->set_format_hint("box.obj");
    v1::PredictResponse response;
    auto ctx = c->context();
    ASSERT_TRUE(c->stub().Predict(ctx.get(), r, &response).ok()) << service.logs_tail();
  }
  {
    v1::PredictRequest r;
    r.mutable_mesh()->mutable_file()->set_data("not a mesh");
    r.mutable_mesh()->mutable_file()->set_format_hint("glb");
    v1::PredictResponse response;
    auto ctx = c->context();
    ASSERT_EQ(c->stub().Predict(ctx.get(), r, &response).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  }

  const std::string dir = service.data_dir();
  const int port = free_port();
  {
    std::ofstream f(dir + "/prometheus.yml");
    f << "global:\n  scrape_interval: 1s\n  evaluation_interval: 1s\n"
         "scrape_configs:\n  - job_name: rig-server\n    static_configs:\n      - targets: ['"
      << service.metrics_address() << "']\n";
  }
  client::SpawnOptions spawn;
  spawn.output_file = dir + "/prometheus.log";
  spawn.die_with_parent = true;
  client::ChildProcess prometheus = client::ChildProcess::spawn(
      {"prometheus", "--config.file=" + dir + "/prometheus.yml", "--storage.tsdb.path=" + dir + "/tsdb",
       "--web.listen-address=127.0.0.1:" + std::to_string(port), "--log.level=warn"},
      spawn);
  const std::string api = "127.0.0.1:" + std::to_string(port);

  const auto up = wait_query(api, "up{job=\"rig-server\"}", 1, std::chrono::seconds(60));
  ASSERT_TRUE(up && *up == 1) << "Prometheus never scraped " << service.metrics_address() << " ("
                              << prometheus.describe() << ")";
  const auto seconds = std::chrono::seconds(20);
  EXPECT_GE(wait_query(api, "autorig_grpc_requests_total{method=\"autorig.v1.RigService/Predict\",code=\"OK\"}", 3,
                       seconds).value_or(0),
            3);
  EXPECT_GE(wait_query(api,
                       "autorig_grpc_requests_total{method=\"autorig.v1.RigService/Predict\",code=\"INVALID_ARGUMENT\"}",
                       1, seconds).value_or(0),
            1);
  EXPECT_GE(wait_query(api, "autorig_grpc_request_duration_seconds_count{method=\"autorig.v1.RigService/Predict\"}", 4,
                       seconds).value_or(0),
            4);
  EXPECT_TRUE(wait_query(api, "autorig_grpc_request_duration_seconds_bucket{le=\"+Inf\"}", 1, seconds));
  EXPECT_GE(wait_query(api, "autorig_predict_batch_size_count", 1, seconds).value_or(0), 1);
  EXPECT_GE(wait_query(api, "autorig_predict_batch_size_sum", 3, seconds).value_or(0), 3);
  EXPECT_TRUE(wait_query(api, "autorig_predict_queue_wait_seconds_count", 1, seconds));
  EXPECT_TRUE(wait_query(api, "autorig_predict_queue_depth", 0, seconds));
  EXPECT_GE(wait_query(api, "autorig_workers_connected", 1, seconds).value_or(0), 1);
  EXPECT_GE(wait_query(api, "autorig_worker_ranks_connected", 2, seconds).value_or(0), 2);
  EXPECT_TRUE(wait_query(api, "autorig_jobs{state=\"JOB_STATE_QUEUED\"}", 0, seconds));
  EXPECT_TRUE(wait_query(api, "autorig_checkpoints_written_total", 0, seconds));
  prometheus.stop(std::chrono::seconds(10));
}

}  // namespace
}  // namespace autorig::itest
