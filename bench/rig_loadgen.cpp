// rig-loadgen: C concurrent RigService.Predict clients on one mesh file, for D seconds or R
// requests; reports count, requests/s, p50/p90/p99 latency, errors by code and the batch
// sizes the server reached (PredictResponse.batch_size).
//
//   rig-loadgen --mesh FILE [--concurrency 1,8,32] [--duration S | --requests R] [--glb]
//               [--server ADDR] [--token T] [--tls-ca FILE] [--timeout S] [--json]
//
// Each concurrency level in the list is one run, one after the other, on one channel.  The
// latency is the client's: from the call to its reply, including serialization; requests
// that fail are counted by code and left out of the latency percentiles.
#include "client/flag_value.h"
#include "client/service_client.h"
#include "client/uint_option.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <map>
#include <mutex>
#include <sstream>
#include <thread>

namespace {

namespace v1 = autorig::v1;
using namespace autorig::client;
using Clock = std::chrono::steady_clock;

struct LoadConfig {
  std::string mesh;
  std::vector<int> concurrency = {1};
  double duration_seconds = 10;
  std::uint64_t requests = 0;  // > 0: this many requests per run instead of a duration
  bool glb = false;
};

struct RunResult {
  int concurrency = 0;
  double seconds = 0;
  std::vector<double> latencies;              // seconds, successful requests
  std::map<std::string, std::uint64_t> errors;  // code name → count
  std::map<std::uint32_t, std::uint64_t> batch_sizes;
  std::string first_error;
};

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const double rank = p * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<std::size_t>(rank);
  const std::size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (rank - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

RunResult run(ServiceClient& client, const v1::PredictRequest& request, const LoadConfig& c, int concurrency) {
  RunResult r;
  r.concurrency = concurrency;
  std::mutex mu;
  std::atomic<std::uint64_t> issued{0};
  const auto start = Clock::now();
  const auto end = start + std::chrono::microseconds(static_cast<long long>(c.duration_seconds * 1e6));
  const auto client_loop = [&] {
    std::vector<double> latencies;
    std::map<std::string, std::uint64_t> errors;
    std::map<std::uint32_t, std::uint64_t> batches;
    std::string first_error;
    for (;;) {
      if (c.requests > 0 ? issued.fetch_add(1) >= c.requests : Clock::now() >= end) break;
      v1::PredictResponse response;
      auto ctx = client.context();
      const auto t0 = Clock::now();
      const grpc::Status st = client.stub().Predict(ctx.get(), request, &response);
      const double dt = std::chrono::duration<double>(Clock::now() - t0).count();
      if (st.ok()) {
        latencies.push_back(dt);
        ++batches[response.batch_size()];
      } else {
        ++errors[status_code_name(st.error_code())];
        if (first_error.empty()) first_error = std::string(status_code_name(st.error_code())) + ": " + st.error_message();
      }
    }
    std::lock_guard lock(mu);
    r.latencies.insert(r.latencies.end(), latencies.begin(), latencies.end());
    for (const auto& [k, n] : errors) r.errors[k] += n;
    for (const auto& [k, n] : batches) r.batch_sizes[k] += n;
    if (r.first_error.empty()) r.first_error = first_error;
  };
  std::vector<std::thread> threads;
  for (int t = 0; t < concurrency; ++t) threads.emplace_back(client_loop);
  for (auto& t : threads) t.join();
  r.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  return r;
}

nlohmann::json to_json(const RunResult& r) {
  std::uint64_t errors = 0;
  for (const auto& [k, n] : r.errors) errors += n;
  nlohmann::json batches = nlohmann::json::object();
  double batch_mean = 0;
  for (const auto& [size, n] : r.batch_sizes) {
    batches[std::to_string(size)] = n;
    batch_mean += static_cast<double>(size) * static_cast<double>(n);
  }
  const auto ok = static_cast<double>(r.latencies.size());
  return {{"concurrency", r.concurrency},
          {"seconds", r.seconds},
          {"count", r.latencies.size() + errors},
          {"ok", r.latencies.size()},
          {"errors", errors},
          {"errors_by_code", r.errors},
          {"requests_per_second", r.seconds > 0 ? ok / r.seconds : 0.0},
          {"latency_seconds",
           {{"p50", percentile(r.latencies, 0.50)},
            {"p90", percentile(r.latencies, 0.90)},
            {"p99", percentile(r.latencies, 0.99)},
            {"max", r.latencies.empty() ? 0.0 : *std::max_element(r.latencies.begin(), r.latencies.end())}}},
          {"batch_size_histogram", batches},
          {"batch_size_mean", ok > 0 ? batch_mean / ok : 0.0},
          {"first_error", r.first_error}};
}

void print_human(const nlohmann::json& j) {
  const auto& l = j["latency_seconds"];
  std::printf("C=%-3d %6llu requests in %6.2f s  %7.2f req/s  p50 %7.1f ms  p90 %7.1f ms  p99 %7.1f ms  errors %llu",
              j["concurrency"].get<int>(), j["count"].get<unsigned long long>(), j["seconds"].get<double>(),
              j["requests_per_second"].get<double>(), 1e3 * l["p50"].get<double>(), 1e3 * l["p90"].get<double>(),
              1e3 * l["p99"].get<double>(), j["errors"].get<unsigned long long>());
  for (const auto& [code, n] : j["errors_by_code"].items()) std::printf(" %s=%llu", code.c_str(), n.get<unsigned long long>());
  std::printf("\n      batch sizes:");
  for (const auto& [size, n] : j["batch_size_histogram"].items())
    std::printf(" %s×%llu", size.c_str(), n.get<unsigned long long>());
  std::printf("  (mean %.2f)\n", j["batch_size_mean"].get<double>());
  if (!j["first_error"].get<std::string>().empty())
    std::printf("      first error: %s\n", j["first_error"].get<std::string>().c_str());
}

std::vector<int> parse_list(const std::string& v) {
  std::vector<int> out;
  std::stringstream s(v);
  for (std::string item; std::getline(s, item, ',');) {
    const auto n = parse_uint_option("--concurrency", item, 4096);
    if (n < 1) throw std::invalid_argument("--concurrency wants numbers ≥ 1");
    out.push_back(static_cast<int>(n));
  }
  if (out.empty()) throw std::invalid_argument("--concurrency wants a list like 1,8,32");
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> args(argv + 1, argv + argc);
  try {
    const ConnectionOptions conn = take_connection_options(args);
    LoadConfig c;
    for (std::size_t i = 0; i < args.size(); ++i) {
      const std::string& a = args[i];
      const auto value = [&]() -> const std::string& { return flag_value(args, i); };
      if (a == "--mesh") c.mesh = value();
      else if (a == "--concurrency") c.concurrency = parse_list(value());
      else if (a == "--duration") c.duration_seconds = static_cast<double>(parse_uint_option(a, value(), 86400));
      else if (a == "--requests") c.requests = parse_uint_option(a, value(), 1ull << 40);
      else if (a == "--glb") c.glb = true;
      else if (a == "--help") {
        std::puts("rig-loadgen --mesh FILE [--concurrency 1,8,32] [--duration S | --requests R] [--glb]\n"
                  "            [--server ADDR] [--token T] [--tls-ca FILE] [--timeout S] [--json]");
        return 0;
      } else throw std::invalid_argument("unknown option " + a);
    }
    if (c.mesh.empty()) throw std::invalid_argument("--mesh FILE is required");
    if (c.requests == 0 && !(c.duration_seconds > 0)) throw std::invalid_argument("--duration wants seconds > 0");

    v1::PredictRequest request;
    request.mutable_mesh()->mutable_file()->set_data(read_file_bytes(c.mesh));
    request.mutable_mesh()->mutable_file()->set_format_hint(c.mesh);
    request.mutable_options()->set_return_glb(c.glb);
    ServiceClient client(conn);
    std::string detail;
    if (!client.health_serving(conn.timeout_seconds, &detail)) {
      std::fprintf(stderr, "rig-loadgen: %s is not SERVING (%s)\n", conn.server.c_str(), detail.c_str());
      return exit_code::kUnavailable;
    }
    nlohmann::json runs = nlohmann::json::array();
    for (const int n : c.concurrency) {
      const nlohmann::json j = to_json(run(client, request, c, n));
      if (!conn.json) print_human(j);
      std::fflush(stdout);
      runs.push_back(j);
    }
    if (conn.json)
      std::printf("%s\n", nlohmann::json{{"server", conn.server}, {"mesh", c.mesh},
                                         {"mesh_bytes", request.mesh().file().data().size()},
                                         {"return_glb", c.glb}, {"runs", runs}}.dump(1).c_str());
    return 0;
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "rig-loadgen: %s\n", e.what());
    return exit_code::kUsage;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rig-loadgen: %s\n", e.what());
    return exit_code::kFailure;
  }
}
