#include "server/metrics_endpoint.h"

#include <utility>

#include "httplib.h"

namespace sparseplan::server {

absl::StatusOr<std::unique_ptr<HttpListener>> StartMetricsEndpoint(const std::string& listen,
                                                                   MetricsEndpointHooks hooks) {
  HttpListenerOptions options;
  options.listen = listen;
  options.flag = "metrics-listen";
  // Scrapes and probes are short. Without keep-alive no idle scraper connection can hold a worker
  // while a liveness probe waits (probes time out after a second).
  options.threads = 4;
  options.keep_alive = false;
  options.max_body_bytes = 1 << 16;
  return HttpListener::Start(options, [hooks = std::move(hooks)](httplib::Server& server) {
    server.Get("/metrics", [hooks](const httplib::Request&, httplib::Response& res) {
      res.set_content(hooks.scrape(), "text/plain; version=0.0.4; charset=utf-8");
    });
    server.Get("/healthz", [](const httplib::Request&, httplib::Response& res) {
      res.set_content("ok\n", "text/plain; charset=utf-8");
    });
    server.Get("/readyz", [hooks](const httplib::Request&, httplib::Response& res) {
      const absl::Status ready = hooks.readiness();
      res.status = ready.ok() ? 200 : 503;
      res.set_content(ready.ok() ? std::string("ready\n") : std::string(ready.message()) + "\n",
                      "text/plain; charset=utf-8");
    });
  });
}

}  // namespace sparseplan::server
