// The operations endpoint: Prometheus metrics and Kubernetes-style probes over plain HTTP, on a port
// of its own so scrapers and probes never compete with API traffic or need API keys.
//
//   GET /metrics  the registry in the Prometheus text format
//   GET /healthz  liveness: 200 while the process serves HTTP at all (also while draining)
//   GET /readyz   readiness: 200 "ready", or 503 with the reason (starting, draining, no model)
#ifndef SPARSEPLAN_SERVER_METRICS_ENDPOINT_H_
#define SPARSEPLAN_SERVER_METRICS_ENDPOINT_H_

#include <functional>
#include <memory>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "server/http_listener.h"

namespace sparseplan::server {

struct MetricsEndpointHooks {
  std::function<std::string()> scrape;      // the exposition text, freshly sampled
  std::function<absl::Status()> readiness;  // OK when ready; otherwise the message says why not
};

// Serves the endpoint on `listen` (host:port; port 0 picks one). The hooks run on the listener's
// threads and must be thread-safe; they must stay valid until the listener is stopped.
absl::StatusOr<std::unique_ptr<HttpListener>> StartMetricsEndpoint(const std::string& listen,
                                                                   MetricsEndpointHooks hooks);

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_METRICS_ENDPOINT_H_
