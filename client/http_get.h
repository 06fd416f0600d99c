// A minimal HTTP/1.0 GET over a plain TCP socket, for local endpoints only: the server's
// Prometheus /metrics (`rigctl serve` waits for its workers there) and a Prometheus
// server's HTTP API in the integration tests.  No TLS, no redirects, no chunked encoding.
#pragma once

#include <optional>
#include <string>

namespace autorig::client {

struct HttpResponse {
  int status = 0;    // 200, 404, …
  std::string body;
};

// `address` is host:port (an IPv4 address or a name getaddrinfo resolves); `target` the
// path and query ("/api/v1/query?query=up").  nullopt when the connection fails or the
// answer is not HTTP; waits at most `timeout_seconds` in all.
std::optional<HttpResponse> http_get(const std::string& address, const std::string& target,
                                     double timeout_seconds = 5);

// A Prometheus text-format sample: the value of the first line that starts with
// `series` followed by a space (e.g. "autorig_workers_connected"), or nullopt.
std::optional<double> prometheus_sample(const std::string& exposition, const std::string& series);

// Percent-encoding of a query parameter value (RFC 3986 unreserved characters kept).
std::string url_encode(const std::string& value);

}  // namespace autorig::client
